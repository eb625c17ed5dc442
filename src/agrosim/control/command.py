"""The drives' command θ_cmd(t), θ̇_cmd(t) of one scenario: the IK reference, or shaped.

Built once per scenario (:func:`build_command`), it evaluates exactly and vectorised at any array
of times. Engines that need the command at single times of their own choosing (the adaptive
analytic integrator) use :meth:`DriveCommand.segment_interpolant`, a cubic spline of the exact
command and its rate on a fine grid inside one smooth piece; its error is O(h⁴ max|θ⁗|) at
h = :data:`INTERPOLATION_STEP_S`, far below anything measured here. Fixed-step engines read the
command at every half step from :meth:`DriveCommand.half_steps`, cached across scenarios that
share the path (a sweep over stiffness builds it once).
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline, PPoly

from agrosim.control.compensation import (
    PiecewiseTorque,
    RelativeFilter,
    controller_model,
    gravity_function,
    rnea_function,
)
from agrosim.model import ArmParameters
from agrosim.scenario import Scenario
from agrosim.scenario.path import Reference
from agrosim.scenario.segments import ReferenceMotion

Array = NDArray[np.float64]

INTERPOLATION_STEP_S = 2.5e-4
"""Node spacing of the point-wise command interpolant [s]."""


class DriveCommand:
    """The command of one scenario's drives, for the nominal arm (what the controller knows).

    ``reference`` is the commanded motion (the scenario's own, or a reshaped one); the scenario
    gives the compensation, the drive values and the controller's model errors.
    """

    def __init__(
        self, reference: ReferenceMotion, scenario: Scenario, arm: ArmParameters, model_file: str
    ) -> None:
        self.reference = reference
        self.scenario = scenario
        self.arm = arm
        mode = scenario.compensation
        self._static: PiecewiseTorque | None = None
        self._torque: PiecewiseTorque | None = None
        self._filter: RelativeFilter | None = None
        self._cache: dict[tuple[float, int], tuple[Array, Array]] = {}
        if mode == "none":
            return
        k, c = scenario.drive_parameters(arm)
        self._k_c = k * scenario.controller_stiffness_scale
        self._c = c
        model = controller_model(model_file, float(scenario.controller_mass_scale))
        end_s = reference.duration_s + scenario.tail_s
        if mode == "static":
            self._static = PiecewiseTorque(reference, arm, gravity_function(model))
        elif scenario.damper == "absolute":
            self._torque = PiecewiseTorque(reference, arm, rnea_function(model))
        else:
            self._filter = RelativeFilter(reference, arm, model, self._k_c, c, end_s)

    @property
    def breakpoints_s(self) -> tuple[float, ...]:
        """Times in (0, T] where the command is not smooth (the profile's phase changes) [s]."""
        return self.reference.breakpoints_s

    def sample(self, t: ArrayLike) -> tuple[Array, Array]:
        """θ_cmd [rad] and θ̇_cmd [rad/s] at times ``t`` [s], each ``t.shape + (3,)``.

        For ``feedback`` it is the equivalent drive's command (see
        :mod:`agrosim.control.compensation`).
        """
        s = self.scenario
        t = np.asarray(t, dtype=float)
        _, q_r, qd_r, qdd_r = self.reference.at(self.arm, t)
        if s.compensation == "none":
            return q_r, qd_r
        if self._static is not None:
            G, G_dot = self._static(t)
            return q_r + G / self._k_c, qd_r + G_dot / self._k_c
        if self._torque is not None:
            tau, tau_dot = self._torque(t)
            q_ff = q_r + (tau + self._c * qd_r) / self._k_c
            qd_ff = qd_r + (tau_dot + self._c * qdd_r) / self._k_c
        else:
            assert self._filter is not None
            e, ed = self._filter(t)
            q_ff, qd_ff = q_r + e, qd_r + ed
        if s.compensation == "feedforward":
            return q_ff, qd_ff
        g = s.feedback_gain
        return (q_ff + g * q_r) / (1 + g), (qd_ff + g * qd_r) / (1 + g)

    def at_rest(self) -> Array:
        """θ_cmd just before the motion starts (t = 0⁻, the arm at rest) [rad]."""
        return self.sample(np.array([-1e-9]))[0][0]

    def segment_interpolant(self, lo: float, hi: float) -> PPoly:
        """θ_cmd and θ̇_cmd over [lo, hi], one smooth piece of the motion, as one (6,) PPoly.

        Cubic splines of each, on nodes :data:`INTERPOLATION_STEP_S` apart, the end nodes moved
        1 ns inward so that a command that jumps at a breakpoint (a feedforward of the
        trapezoid's acceleration steps) is taken from the inside of the piece.
        """
        n = max(4, int(np.ceil((hi - lo) / INTERPOLATION_STEP_S)) + 1)
        nodes = np.linspace(lo, hi, n)
        inner = nodes.copy()
        inner[0], inner[-1] = lo + 1e-9, hi - 1e-9
        q, qd = self.sample(inner)
        spline = CubicSpline(nodes, np.concatenate([q, qd], axis=-1), axis=0)
        return PPoly(spline.c, spline.x, extrapolate=True)

    def half_steps(self, timestep_s: float, nstep: int) -> tuple[Array, Array]:
        """θ_cmd and θ̇_cmd at t = j·dt/2 for j = 0 … 2·nstep, each (2 nstep + 1, 3), read-only.

        Even rows are step boundaries, odd rows step midpoints: the RK4 stages of the batched
        analytic engine and the held controls of MuJoCo both read from this one grid. Without
        compensation the command depends only on the path, the IK branch and the geometry, so it
        is cached on those: sweeps over drive stiffness, damping or payload build it once (for
        a line; other motions cache per command).
        """
        if self.scenario.compensation == "none" and isinstance(self.reference, Reference):
            return _reference_half_steps(
                self.reference, self.arm.geometry(), float(timestep_s), int(nstep)
            )
        key = (float(timestep_s), int(nstep))
        if key not in self._cache:
            self._cache[key] = _frozen(self.sample(0.5 * timestep_s * np.arange(2 * nstep + 1)))
        return self._cache[key]


def _frozen(qs: tuple[Array, Array]) -> tuple[Array, Array]:
    for x in qs:
        x.flags.writeable = False
    return qs


@functools.lru_cache(maxsize=128)
def _reference_half_steps(
    reference: Reference, geometry: ArmParameters, timestep_s: float, nstep: int
) -> tuple[Array, Array]:
    _, q, qd, _ = reference.at(geometry, 0.5 * timestep_s * np.arange(2 * nstep + 1))
    return _frozen((q, qd))


def clear_cache() -> None:
    """Forget every cached reference command (benchmarks measure cold builds with it)."""
    _reference_half_steps.cache_clear()


def build_command(
    scenario: Scenario,
    arm: ArmParameters,
    model_file: str,
    reference: ReferenceMotion | None = None,
) -> DriveCommand:
    """The drive command of ``scenario`` (along ``reference``, default its own motion)."""
    return DriveCommand(reference or scenario.motion, scenario, arm, model_file)

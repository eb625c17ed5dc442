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

from collections import OrderedDict
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim.control.compensation import (
    FILTER_STEP_S,
    TORQUE_NODE_S,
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

if TYPE_CHECKING:
    from scipy.interpolate import PPoly

Array = NDArray[np.float64]

INTERPOLATION_STEP_S = 2.5e-4
"""Node spacing of the point-wise command interpolant [s]."""
SAMPLE_BYTES = 480
"""Peak memory of evaluating the command at one time [bytes]: the IK of the path and its
temporaries (measured 409 B per time with ``tracemalloc``, tests/test_budget.py)."""
KEPT_BYTES = 48
"""Memory a half-step grid keeps per time: θ_cmd and θ̇_cmd, 6 float64 [bytes]."""
FILTER_BYTES = 600
"""Peak memory per node of the relative-damper feedforward filter [bytes] (measured 460)."""
INTERPOLANT_BYTES = 900
"""Peak memory per node of :meth:`DriveCommand.segment_interpolant` [bytes]: the command
sampled there, the spline's coefficients (4 × 6 float64) and their copy."""
CACHE_BYTES = 256 * 1024**2
"""Most memory the cache of reference half-step grids keeps [bytes]."""
SAMPLE_BLOCK = 65536
"""Times evaluated at once: longer arrays are sampled block by block, so that evaluating the
command needs at most SAMPLE_BLOCK × :data:`SAMPLE_BYTES` beyond its result."""


def sampling_bytes(n: int) -> float:
    """Peak memory of sampling the command at ``n`` times, besides the result [bytes]."""
    return min(n, SAMPLE_BLOCK) * SAMPLE_BYTES


def _in_blocks(f: Callable[[Array], tuple[Array, Array]], t: Array) -> tuple[Array, Array]:
    """``f`` (two (…, 3) results) evaluated on ``t`` block by block, results filled in place."""
    flat = t.reshape(-1)
    a, b = np.empty((flat.size, 3)), np.empty((flat.size, 3))
    for lo in range(0, flat.size, SAMPLE_BLOCK):
        a[lo : lo + SAMPLE_BLOCK], b[lo : lo + SAMPLE_BLOCK] = f(flat[lo : lo + SAMPLE_BLOCK])
    return a.reshape((*t.shape, 3)), b.reshape((*t.shape, 3))


def command_bytes(scenario: Scenario, duration_s: float | None = None) -> float:
    """Memory that building the drive command of ``scenario`` allocates [bytes] (an estimate).

    ``duration_s`` is the motion's time [s] when the plan follows a motion of its own (a pick
    cycle's), else the scenario's path's.

    Nothing for the IK reference itself (it is evaluated when sampled, see
    :data:`SAMPLE_BYTES`); for a compensation, its torque nodes along the motion, and for the
    feedforward of the relative damper, the filter's grid over the whole run.
    """
    if scenario.compensation == "none":
        return 0.0
    motion_s = scenario.duration_s if duration_s is None else duration_s
    need = motion_s / TORQUE_NODE_S * SAMPLE_BYTES
    if scenario.compensation != "static" and scenario.damper == "relative":
        need += (motion_s + scenario.tail_s) / FILTER_STEP_S * FILTER_BYTES
    return need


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
        if t.size > SAMPLE_BLOCK:  # in blocks, so that the IK's temporaries stay small
            return _in_blocks(self.sample, t)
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
        from scipy.interpolate import CubicSpline, PPoly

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


_HALF_STEPS: OrderedDict[tuple[Reference, ArmParameters, float, int], tuple[Array, Array]] = (
    OrderedDict()
)


def _reference_half_steps(
    reference: Reference, geometry: ArmParameters, timestep_s: float, nstep: int
) -> tuple[Array, Array]:
    """The IK reference's half-step grid, from a cache that keeps at most :data:`CACHE_BYTES`."""
    key = (reference, geometry, timestep_s, nstep)
    if key in _HALF_STEPS:
        _HALF_STEPS.move_to_end(key)
        return _HALF_STEPS[key]
    times = 0.5 * timestep_s * np.arange(2 * nstep + 1, dtype=np.float64)
    value = _frozen(_in_blocks(lambda x: reference.at(geometry, x)[1:3], times))
    _HALF_STEPS[key] = value
    kept = sum(a.nbytes + b.nbytes for a, b in _HALF_STEPS.values())
    while kept > CACHE_BYTES and len(_HALF_STEPS) > 1:  # the newest entry always stays
        _, (a, b) = _HALF_STEPS.popitem(last=False)
        kept -= a.nbytes + b.nbytes
    return value


def clear_cache() -> None:
    """Forget every cached reference command (benchmarks measure cold builds with it)."""
    _HALF_STEPS.clear()


def build_command(
    scenario: Scenario,
    arm: ArmParameters,
    model_file: str,
    reference: ReferenceMotion | None = None,
) -> DriveCommand:
    """The drive command of ``scenario`` (along ``reference``, default its own motion)."""
    return DriveCommand(reference or scenario.motion, scenario, arm, model_file)

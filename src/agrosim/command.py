"""The drives' command θ_cmd(t), θ̇_cmd(t): IK of the path, exact on arrays, fast at a point.

Without compensation (the paper's setup) the drive is commanded the IK reference itself. Engines
that need the command at arbitrary single times (the adaptive analytic integrator) use
:meth:`DriveCommand.at`, a piecewise cubic Hermite interpolant of the exact command and its rate on
a fine grid that includes the profile's breakpoints, so every piece is smooth: its error is
O(h⁴ max|θ⁗|) ≈ 1e-13 rad at the default h = 0.25 ms, far below anything measured here.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline, PPoly

from agrosim.compensation import shaped_command
from agrosim.model import ArmParameters
from agrosim.scenario import Scenario

INTERPOLATION_STEP_S = 2.5e-4
"""Node spacing of the point-wise command interpolant [s]."""


@dataclass(frozen=True)
class DriveCommand:
    """The command of one scenario's drives."""

    scenario: Scenario
    arm: ArmParameters

    def sample(self, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """θ_cmd [rad] and θ̇_cmd [rad/s] at times ``t`` [s], each ``t.shape + (3,)``.

        The IK reference itself, or its shaped version (:mod:`agrosim.compensation`).
        """
        return shaped_command(self.scenario, self.arm, np.asarray(t, dtype=float))

    def at_rest(self) -> NDArray[np.float64]:
        """θ_cmd just before the motion starts (t = 0⁻, the arm at rest) [rad]."""
        return self.sample(np.array([-1e-9]))[0][0]

    def segment_interpolant(self, lo: float, hi: float) -> PPoly:
        """θ_cmd and θ̇_cmd over [lo, hi], one piece of the motion, as one stacked (6,) PPoly.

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


def half_step_command(
    scenario: Scenario, arm: ArmParameters, timestep_s: float, nstep: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """θ_cmd and θ̇_cmd at every half step, t = j·dt/2 for j = 0 … 2·nstep, each (2 nstep + 1, 3).

    Even rows are step boundaries, odd rows step midpoints: the RK4 stages of the batched
    analytic engine and the held controls of MuJoCo both read from this one grid. The command
    depends only on the path, the IK branch and the geometry, so it is cached on those: sweeps
    over drive stiffness, damping or payload build it once.
    """
    if scenario.compensation != "none":  # a shaped command depends on drives and masses too
        return _half_step_command(replace(scenario, name=""), arm, timestep_s, nstep)
    kinematic: dict[str, Any] = dict.fromkeys(("stiffness_nm_per_rad", "damping_nms_per_rad"))
    key = replace(scenario, **kinematic, damping="relative", initial="equilibrium", name="")
    return _half_step_command(key, arm.geometry(), timestep_s, nstep)


@functools.lru_cache(maxsize=128)
def _half_step_command(
    scenario: Scenario, geometry: ArmParameters, timestep_s: float, nstep: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    q, qd = DriveCommand(scenario, geometry).sample(0.5 * timestep_s * np.arange(2 * nstep + 1))
    q.flags.writeable = False
    qd.flags.writeable = False
    return q, qd

"""The drives' command θ_cmd(t), θ̇_cmd(t): IK of the path, exact on arrays, fast at a point.

Without compensation (the paper's setup) the drive is commanded the IK reference itself. Engines
that need the command at arbitrary single times (the adaptive analytic integrator) use
:meth:`DriveCommand.at`, a piecewise cubic Hermite interpolant of the exact command and its rate on
a fine grid that includes the profile's breakpoints, so every piece is smooth: its error is
O(h⁴ max|θ⁗|) ≈ 1e-13 rad at the default h = 0.25 ms, far below anything measured here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicHermiteSpline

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
        """Exact θ_cmd [rad] and θ̇_cmd [rad/s] at times ``t`` [s], each ``t.shape + (3,)``."""
        _, q, qd, _ = self.scenario.reference(self.arm, t)
        return q, qd

    def interpolant(self) -> CubicHermiteSpline:
        """Cubic Hermite spline of θ_cmd(t) over [0, T + tail] (its derivative gives θ̇_cmd)."""
        end = self.scenario.end_time_s
        n = max(2, int(np.ceil(end / INTERPOLATION_STEP_S)) + 1)
        nodes = np.union1d(np.linspace(0.0, end, n), self.scenario.path.profile.breakpoints_s)
        nodes = nodes[nodes <= end]
        q, qd = self.sample(nodes)
        return CubicHermiteSpline(nodes, q, qd, axis=0)

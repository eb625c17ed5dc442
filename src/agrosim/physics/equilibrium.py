"""Static equilibrium of the compliant arm: k(θ_cmd − θ) = G(θ), at rest under gravity."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim.errors import SimulationError
from agrosim.model import ArmParameters
from agrosim.physics.dynamics import gravity, gravity_jacobian

TOLERANCE_NM = 1e-10
"""Largest residual |k(θ_cmd − θ) − G(θ)| accepted [N·m]."""


def static_equilibrium(
    arm: ArmParameters, q_cmd: ArrayLike, stiffness: ArrayLike
) -> NDArray[np.float64]:
    """Link angles at rest under gravity with the drives commanded to ``q_cmd``.

    Newton's method on f(θ) = k(θ_cmd − θ) − G(θ), started from θ_cmd; the drive springs are
    three orders of magnitude stiffer than gravity's stiffness ∂G/∂θ, so it converges in a few
    steps.

    Args:
        arm: Arm parameters.
        q_cmd: Commanded angles (..., 3) [rad].
        stiffness: k per joint (3,) [N·m/rad].

    Returns:
        θ (..., 3) [rad] with residual below :data:`TOLERANCE_NM`.
    """
    q_cmd = np.asarray(q_cmd, dtype=float)
    k = np.broadcast_to(np.asarray(stiffness, dtype=float), (3,))
    q = q_cmd.copy()
    for _ in range(50):
        f = k * (q_cmd - q) - gravity(arm, q)
        if np.max(np.abs(f)) < TOLERANCE_NM:
            return q
        jac = -np.diag(k) - gravity_jacobian(arm, q)
        step = np.linalg.solve(jac, f[..., None])[..., 0]
        q = q - step
        if np.max(np.abs(step)) < 1e-15:  # converged to rounding (stiff drives: f ~ k·eps)
            return q
    shown = ", ".join(f"{x:.4g}" for x in np.ravel(q_cmd)[:3])
    raise SimulationError(
        f"the drives (k = {', '.join(f'{x:g}' for x in k)} N·m/rad) cannot hold the arm at rest "
        f"against gravity at θ_cmd = ({shown}) rad: its static equilibrium does not converge; "
        "use stiffer drives or a smaller payload"
    )

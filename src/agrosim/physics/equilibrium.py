"""Static equilibrium of the compliant arm at rest under gravity, for both drive models.

The paper's drive: k(θ_cmd − θ) = G(θ). The two-inertia drive: k(θ − q) = G(q) at the link and
K_p(θ_cmd − θ) + τ_ff = G(q) at the motor (:func:`two_inertia_equilibrium`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim.errors import DriveError, SimulationError
from agrosim.model import ArmParameters
from agrosim.physics.dynamics import gravity, gravity_jacobian
from agrosim.physics.two_inertia import TwoInertiaDrive

Array = NDArray[np.float64]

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


@dataclass(frozen=True)
class TwoInertiaRest:
    """The arm at rest under gravity with two-inertia drives commanded to θ_cmd (and τ_ff)."""

    q: Array
    """Link angles (3,) [rad]."""
    theta: Array
    """Motor angles, link side (3,) [rad]."""
    tau_m: Array
    """Motor torque = transmission torque = G(q), (3,) [N·m]."""
    residual_nm: float
    """max |k(θ − q) − G(q)|, |K_p(θ_cmd − θ − γq) + τ_ff − k(θ − q)| [N·m]."""

    @property
    def state(self) -> Array:
        """The state y = (q, θ, 0, 0), (12,)."""
        return np.concatenate([self.q, self.theta, np.zeros(6)])


def two_inertia_equilibrium(
    arm: ArmParameters,
    drive: TwoInertiaDrive,
    theta_cmd: ArrayLike,
    tau_ff: ArrayLike | None = None,
    feedback_gain: float = 0.0,
) -> TwoInertiaRest:
    """The rest state of the arm with two-inertia drives for a held command.

    At rest the link, rotor and motor balances read τ_s = k(θ − q) = G(q), τ_m = τ_s and
    τ_m = K_p(θ_cmd − θ − γq) + τ_ff (:mod:`agrosim.physics.two_inertia`; De Luca & Book 2008,
    §13.1.3, the equilibrium of motor PD regulation). With θ = q + G(q)/k this leaves
    f(q) = K_p(θ_cmd − (1 + γ)q − G(q)/k) + τ_ff − G(q) = 0, solved by Newton's method with
    ∂f/∂q = −K_p((1 + γ)I + ∂G/∂q / k) − ∂G/∂q. The motor must deliver G(q) unclipped.

    Args:
        arm: Arm parameters.
        drive: The drive.
        theta_cmd: Held motor command (3,) [rad].
        tau_ff: Held feedforward torque (3,) [N·m] (default 0).
        feedback_gain: γ of link-side feedback [1].

    Raises:
        DriveError: a joint's static torque need exceeds its torque limit (one line).
        SimulationError: Newton's method did not converge.
    """
    theta_cmd = np.asarray(theta_cmd, dtype=float)
    ff = np.zeros(3) if tau_ff is None else np.asarray(tau_ff, dtype=float)
    k, kp, g = drive.k, drive.kp, feedback_gain
    q = (theta_cmd + (ff - gravity(arm, theta_cmd)) * (1 / kp + 1 / k)) / (1 + g)
    for _ in range(50):
        G = gravity(arm, q)
        dG = gravity_jacobian(arm, q)
        f = kp * (theta_cmd - (1 + g) * q - G / k) + ff - G
        jac = -np.diag(kp * (1 + g)) - (kp / k)[:, None] * dG - dG
        step = np.linalg.solve(jac, f)
        q = q - step
        if np.max(np.abs(f)) < TOLERANCE_NM or np.max(np.abs(step)) < 1e-15:
            break
    else:
        raise SimulationError(
            f"the static equilibrium for command {theta_cmd.tolist()} rad did not converge"
        )
    G = gravity(arm, q)
    theta = q + G / k
    tau_s = k * (theta - q)
    tau_m = kp * (theta_cmd - theta - g * q) + ff
    residual = float(max(np.max(np.abs(tau_s - G)), np.max(np.abs(tau_m - tau_s))))
    over = np.flatnonzero(np.abs(G) > drive.tau_max)
    if over.size:
        i = int(over[0])
        raise DriveError(
            f"joint {i + 1} needs {abs(G[i]):.6g} N·m to hold the arm at rest, above its torque "
            f"limit {drive.tau_max[i]:.6g} N·m; raise torque_limit_nm"
        )
    return TwoInertiaRest(q=q, theta=theta, tau_m=G, residual_nm=residual)

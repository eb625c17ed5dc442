"""Forward and inverse kinematics of the RRR chain, its Jacobian and the Jacobian's derivative.

All functions are pure, take arrays with a leading batch axis ``(..., 3)`` and return arrays of
the same leading shape. Angles are the paper's θ1 (about the vertical), θ2 (elevation of link 2),
θ3 (elbow, relative to link 2) in [rad]; positions of P are in the base frame in [m].
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim.choices import BRANCH, DEFAULT_BRANCH, Branch
from agrosim.errors import WorkspaceError
from agrosim.model import ArmParameters
from agrosim.physics.jets import Jet, sin_cos, stack

BASE_AXIS_TOLERANCE_M = 1e-9
"""Distance from the vertical base axis below which θ1 is undefined [m]."""


def forward(arm: ArmParameters, q: ArrayLike) -> NDArray[np.float64]:
    """Position of P for joint angles ``q`` — eqs (4)–(6).

    Args:
        arm: Arm parameters (λ1, l2, l3 are used).
        q: Joint angles (..., 3) in [rad].

    Returns:
        P in the base frame, (..., 3) in [m].
    """
    q = np.asarray(q, dtype=float)
    t1, t2, t3 = q[..., 0], q[..., 1], q[..., 2]
    rho = arm.l2 * np.cos(t2) + arm.l3 * np.cos(t2 + t3)  # horizontal reach
    return np.stack(
        [
            np.cos(t1) * rho,  # eq. (4)
            np.sin(t1) * rho,  # eq. (5)
            arm.l3 * np.sin(t2 + t3) + arm.l2 * np.sin(t2) + arm.lambda1,  # eq. (6)
        ],
        axis=-1,
    )


def check_reachable(arm: ArmParameters, p: ArrayLike) -> None:
    """Raise :class:`WorkspaceError` naming the first point of ``p`` (..., 3) IK cannot solve."""
    p = np.asarray(p, dtype=float)
    flat = p.reshape(-1, 3)
    bad = ~np.isfinite(flat).all(axis=-1)
    if bad.any():
        pt = flat[np.argmax(bad)]
        raise WorkspaceError(
            f"point {format_point(pt)} m is not finite; coordinates must be finite"
        )
    r = np.hypot(flat[:, 0], flat[:, 1])
    dist = np.hypot(r, flat[:, 2] - arm.lambda1)
    inner, outer = abs(arm.l2 - arm.l3), arm.l2 + arm.l3
    out = (dist > outer) | (dist < inner)
    if out.any():
        i = int(np.argmax(out))
        raise WorkspaceError(
            f"point {format_point(flat[i])} m is {dist[i]:.6g} m from the shoulder (0, 0, "
            f"{arm.lambda1:g}); reachable distances are {inner:g} to {outer:g} m"
        )
    axis = r < BASE_AXIS_TOLERANCE_M
    if axis.any():
        i = int(np.argmax(axis))
        raise WorkspaceError(
            f"point {format_point(flat[i])} m lies on the base axis x = y = 0, where θ1 is "
            f"undefined; keep P at least {BASE_AXIS_TOLERANCE_M:g} m from it"
        )


def inverse(
    arm: ArmParameters, p: ArrayLike, branch: Branch = DEFAULT_BRANCH
) -> NDArray[np.float64]:
    """Joint angles that put P at ``p`` — eqs (7)–(9), with the audit's corrections.

    θ1 = atan2(p_y, p_x) (eq. 7 prints atan2(p_y, p_z), a misprint); θ2 from eq. (8) as printed,
    with sign ``+`` (``up``) or ``−`` (``down``); θ3 = ∓atan2(√(1 − d²), d), the sign of eq. (9)
    that matches the chosen branch of eq. (8) (eq. 9 prints only ``+``, which belongs to ``down``).

    Args:
        arm: Arm parameters (λ1, l2, l3 are used).
        p: Positions of P (..., 3) in [m].
        branch: ``up`` (default, the printed ``+`` of eq. 8) or ``down``.

    Returns:
        Joint angles (..., 3) in [rad]; θ1 in (−π, π].

    Raises:
        WorkspaceError: a point is out of reach, on the base axis, or not finite.
    """
    BRANCH.check(branch)
    p = np.asarray(p, dtype=float)
    check_reachable(arm, p)
    px, py, pz = p[..., 0], p[..., 1], p[..., 2]
    l2, l3, lam = arm.l2, arm.l3, arm.lambda1
    t1 = np.arctan2(py, px)  # eq. (7), corrected
    a = 2 * l2 * (px * np.cos(t1) + py * np.sin(t1))
    b = 2 * l2 * (pz - lam)
    c = px**2 + py**2 + pz**2 + lam**2 + l2**2 - l3**2 - 2 * pz * lam
    sign = 1.0 if branch == "up" else -1.0
    root = np.sqrt(np.clip(a**2 + b**2 - c**2, 0.0, None))
    t2 = np.arctan2(b, a) + sign * np.arctan2(root, c)  # eq. (8)
    d = (px**2 + py**2 + (pz - lam) ** 2 - l2**2 - l3**2) / (2 * l2 * l3)
    t3 = -sign * np.arctan2(np.sqrt(np.clip(1 - d**2, 0.0, None)), d)  # eq. (9), signed
    t2 = np.where(t2 > np.pi, t2 - 2 * np.pi, np.where(t2 <= -np.pi, t2 + 2 * np.pi, t2))
    # wrapped to (−π, π]: the two atan2 terms sum to within (−2π, 2π]
    return np.stack([t1, t2, t3], axis=-1)


def jacobian(arm: ArmParameters, q: ArrayLike) -> NDArray[np.float64]:
    """Jacobian ∂p/∂q of P's position, (..., 3, 3) in [m/rad]; rows x, y, z; columns θ1..θ3."""
    q = np.asarray(q, dtype=float)
    t1, t2, t3 = q[..., 0], q[..., 1], q[..., 2]
    s1, c1 = np.sin(t1), np.cos(t1)
    s2, c2 = np.sin(t2), np.cos(t2)
    s23, c23 = np.sin(t2 + t3), np.cos(t2 + t3)
    rho = arm.l2 * c2 + arm.l3 * c23
    rho2, rho3 = -arm.l2 * s2 - arm.l3 * s23, -arm.l3 * s23  # ∂ρ/∂θ2, ∂ρ/∂θ3
    z2, z3 = arm.l2 * c2 + arm.l3 * c23, arm.l3 * c23  # ∂p_z/∂θ2, ∂p_z/∂θ3
    zero = np.zeros_like(t1)
    return np.stack(
        [
            np.stack([-s1 * rho, c1 * rho2, c1 * rho3], axis=-1),
            np.stack([c1 * rho, s1 * rho2, s1 * rho3], axis=-1),
            np.stack([zero, z2, z3], axis=-1),
        ],
        axis=-2,
    )


def jacobian_dot(arm: ArmParameters, q: ArrayLike, qd: ArrayLike) -> NDArray[np.float64]:
    """Time derivative dJ/dt of :func:`jacobian` along joint velocities ``qd`` [rad/s].

    Returns:
        (..., 3, 3) in [m/(rad·s)].
    """
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    t1, t2, t3 = q[..., 0], q[..., 1], q[..., 2]
    w1, w2, w23 = qd[..., 0], qd[..., 1], qd[..., 1] + qd[..., 2]
    s1, c1 = np.sin(t1), np.cos(t1)
    s2, c2 = np.sin(t2), np.cos(t2)
    s23, c23 = np.sin(t2 + t3), np.cos(t2 + t3)
    l2, l3 = arm.l2, arm.l3
    rho = l2 * c2 + l3 * c23
    rho2, rho3 = -l2 * s2 - l3 * s23, -l3 * s23
    rho_d = rho2 * w2 + rho3 * qd[..., 2]  # dρ/dt
    rho2_d = -l2 * c2 * w2 - l3 * c23 * w23  # d(∂ρ/∂θ2)/dt
    rho3_d = -l3 * c23 * w23
    z2_d = -l2 * s2 * w2 - l3 * s23 * w23
    z3_d = -l3 * s23 * w23
    zero = np.zeros_like(t1)
    return np.stack(
        [
            np.stack(
                [
                    -c1 * w1 * rho - s1 * rho_d,
                    -s1 * w1 * rho2 + c1 * rho2_d,
                    -s1 * w1 * rho3 + c1 * rho3_d,
                ],
                axis=-1,
            ),
            np.stack(
                [
                    -s1 * w1 * rho + c1 * rho_d,
                    c1 * w1 * rho2 + s1 * rho2_d,
                    c1 * w1 * rho3 + s1 * rho3_d,
                ],
                axis=-1,
            ),
            np.stack([zero, z2_d, z3_d], axis=-1),
        ],
        axis=-2,
    )


SINGULARITY_TOLERANCE = 1e-6
"""|det J| / (l2 l3 (l2 + l3)) below which a pose counts as singular (stretched, folded, or on
the base axis): joint rates are not defined there."""


def joint_motion(
    arm: ArmParameters,
    p: ArrayLike,
    v: ArrayLike,
    a: ArrayLike,
    branch: Branch = DEFAULT_BRANCH,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Joint angles, velocities and accelerations from P's position, velocity and acceleration.

    q from :func:`inverse` (eqs 7–9); q̇ = J⁻¹ v and q̈ = J⁻¹ (a − J̇ q̇), their time derivatives,
    solved in closed form in the cylindrical frame of the arm's plane, where P = (ρ, θ1, z) with
    ρ = l2 c2 + l3 c23 and z = λ1 + l2 s2 + l3 s23 (eqs 4–6):

    * v: v_φ = ρ θ̇1, and (v_r, v_z) = [[ρ₂, ρ₃], [z₂, z₃]] (θ̇2, θ̇3) with ρ_k = ∂ρ/∂θk,
      z_k = ∂z/∂θk (:func:`jacobian_solve`);
    * a: a_φ = ρ θ̈1 + 2 ρ̇ θ̇1 and a_r = ρ̈ − ρ θ̇1², with ρ̈ = ρ₂ θ̈2 + ρ₃ θ̈3 − l2 c2 θ̇2² −
      l3 c23 (θ̇2 + θ̇3)² and z̈ = z₂ θ̈2 + z₃ θ̈3 − l2 s2 θ̇2² − l3 s23 (θ̇2 + θ̇3)², the same
      2×2 system for (θ̈2, θ̈3). This equals J⁻¹ (a − J̇ q̇) with :func:`jacobian_dot` (tests,
      to rounding) in a third of its time: the trigonometry is done once.

    Args:
        arm: Arm parameters.
        p: Positions (..., 3) in [m].
        v: Velocities (..., 3) in [m/s].
        a: Accelerations (..., 3) in [m/s²].
        branch: IK branch.

    Returns:
        (q, qd, qdd), each (..., 3), in [rad], [rad/s], [rad/s²].

    Raises:
        WorkspaceError: a point is out of reach or at a singular pose.
    """
    q = inverse(arm, p, branch)
    l2, l3 = arm.l2, arm.l3
    s1, c1 = np.sin(q[..., 0]), np.cos(q[..., 0])
    s2, c2 = np.sin(q[..., 1]), np.cos(q[..., 1])
    t23 = q[..., 1] + q[..., 2]
    s23, c23 = np.sin(t23), np.cos(t23)
    rho = l2 * c2 + l3 * c23
    det = -rho * l2 * l3 * np.sin(q[..., 2])  # jacobian_determinant
    singular = np.abs(det) < SINGULARITY_TOLERANCE * l2 * l3 * (l2 + l3)
    if np.any(singular):
        flat = np.asarray(p, dtype=float).reshape(-1, 3)
        i = int(np.argmax(singular.reshape(-1)))
        raise WorkspaceError(
            f"point {format_point(flat[i])} m is at a singular pose (|det J| = "
            f"{abs(det.reshape(-1)[i]):.3g} m³, arm stretched, folded or over the base axis); "
            f"keep the path away from the workspace boundary and the base axis"
        )
    v, a = np.asarray(v, dtype=float), np.asarray(a, dtype=float)
    rho3 = -l3 * s23
    rho2 = -l2 * s2 + rho3
    z3 = l3 * c23
    z2 = l2 * c2 + z3
    det2 = rho2 * z3 - rho3 * z2
    v_r, v_phi = c1 * v[..., 0] + s1 * v[..., 1], c1 * v[..., 1] - s1 * v[..., 0]
    w1 = v_phi / rho
    w2 = (z3 * v_r - rho3 * v[..., 2]) / det2
    w3 = (rho2 * v[..., 2] - z2 * v_r) / det2
    sq2, sq23 = w2 * w2, (w2 + w3) ** 2
    a_r = c1 * a[..., 0] + s1 * a[..., 1] + rho * w1 * w1 + l2 * c2 * sq2 + l3 * c23 * sq23
    a_z = a[..., 2] + l2 * s2 * sq2 + l3 * s23 * sq23
    a_phi = c1 * a[..., 1] - s1 * a[..., 0]
    qdd = np.stack(
        [
            (a_phi - 2 * v_r * w1) / rho,  # ρ̇ = v_r
            (z3 * a_r - rho3 * a_z) / det2,
            (rho2 * a_z - z2 * a_r) / det2,
        ],
        axis=-1,
    )
    return q, np.stack([w1, w2, w3], axis=-1), qdd


def jacobian_determinant(arm: ArmParameters, q: ArrayLike) -> NDArray[np.float64]:
    """Determinant of J(q): −ρ l2 l3 sin θ3 [m³], with ρ the horizontal reach.

    It vanishes on the base axis (ρ = 0) and with the arm stretched or folded (sin θ3 = 0).
    """
    q = np.asarray(q, dtype=float)
    rho = arm.l2 * np.cos(q[..., 1]) + arm.l3 * np.cos(q[..., 1] + q[..., 2])
    return -rho * arm.l2 * arm.l3 * np.sin(q[..., 2])


def jacobian_solve(arm: ArmParameters, q: ArrayLike, rhs: ArrayLike) -> NDArray[np.float64]:
    """Solve J(q) x = rhs in closed form, (..., 3).

    J's first column is ρ times the azimuthal unit vector e_φ = (−s1, c1, 0), orthogonal to the
    other two columns, which lie in the arm's plane spanned by e_r = (c1, s1, 0) and e_z. So
    x1 = rhs·e_φ / ρ, and (x2, x3) solve the 2×2 system [[∂ρ/∂θ2, ∂ρ/∂θ3], [∂z/∂θ2, ∂z/∂θ3]]
    against (rhs·e_r, rhs_z).
    """
    q, rhs = np.asarray(q, dtype=float), np.asarray(rhs, dtype=float)
    s1, c1 = np.sin(q[..., 0]), np.cos(q[..., 0])
    s2, c2 = np.sin(q[..., 1]), np.cos(q[..., 1])
    s23, c23 = np.sin(q[..., 1] + q[..., 2]), np.cos(q[..., 1] + q[..., 2])
    rho = arm.l2 * c2 + arm.l3 * c23
    rho2, rho3 = -arm.l2 * s2 - arm.l3 * s23, -arm.l3 * s23
    z2, z3 = arm.l2 * c2 + arm.l3 * c23, arm.l3 * c23
    u_phi = -s1 * rhs[..., 0] + c1 * rhs[..., 1]
    u_r = c1 * rhs[..., 0] + s1 * rhs[..., 1]
    u_z = rhs[..., 2]
    det2 = rho2 * z3 - rho3 * z2
    return np.stack(
        [u_phi / rho, (z3 * u_r - rho3 * u_z) / det2, (rho2 * u_z - z2 * u_r) / det2], axis=-1
    )


def forward_jet(arm: ArmParameters, q: Jet) -> Jet:
    """Eqs (4)–(6) applied to a jet of joint angles (batch (..., 3)): the jet of P (..., 3) [m]."""
    s1, c1 = sin_cos(q[..., 0])
    s2, c2 = sin_cos(q[..., 1])
    s23, c23 = sin_cos(q[..., 1] + q[..., 2])
    rho = arm.l2 * c2 + arm.l3 * c23
    return stack([c1 * rho, s1 * rho, arm.l3 * s23 + arm.l2 * s2 + arm.lambda1], axis=-1)


def joint_jet(arm: ArmParameters, p: Jet, branch: Branch = DEFAULT_BRANCH) -> Jet:
    """The joint reference's jet from the jet of P: exact derivatives of eqs (7)–(9) in time.

    The k-th Taylor coefficient of FK(q(t)) is J(q0) q_k plus a polynomial in q_1 … q_(k−1), so
    order by order q_k = J(q0)⁻¹ (p_k − [FK(q_0 + … + q_(k−1) τ^(k−1))]_k), with q0 the IK
    solution (:func:`inverse`) and J⁻¹ the closed-form solve (:func:`jacobian_solve`). This is
    q̇ = J⁻¹v, q̈ = J⁻¹(a − J̇q̇) and their continuations q⃛ = J⁻¹(j − 2J̇q̈ − J̈q̇), … to any
    order, without writing J̈ and J⃛ by hand; exact up to rounding (tests compare it with
    :func:`joint_motion` and finite differences).

    Args:
        arm: Arm parameters.
        p: Jet of P, coefficients (K + 1, ..., 3) [m/s^k / k!].
        branch: IK branch.

    Returns:
        Jet of q, coefficients (K + 1, ..., 3) [rad/s^k / k!].

    Raises:
        WorkspaceError: a point is out of reach.
    """
    c = np.zeros_like(p.c)
    c[0] = inverse(arm, p.c[0], branch)
    for k in range(1, p.order + 1):
        r = forward_jet(arm, Jet(c[: k + 1])).c[k]  # c[k] is still 0 here
        c[k] = jacobian_solve(arm, c[0], p.c[k] - r)
    return Jet(c)


def format_point(p: NDArray[np.float64]) -> str:
    """A point as ``(x, y, z)`` with six significant digits, for error messages."""
    return "(" + ", ".join(f"{x:.6g}" for x in p) + ")"

"""The arm's equations of motion, M(q) q̈ + h(q, q̇) + G(q) = τ: derived and as printed.

``derived`` is this project's Lagrange-II derivation (below), checked against Pinocchio and
MuJoCo by the test suite; ``printed`` is eqs (1)–(3) with the coefficients d_ijk exactly as the
paper prints them (:mod:`agrosim.physics.printed`), kept for comparison (the audit in
:mod:`agrosim.studies.audit` shows where they differ).

Derivation. Link i ≥ 2 has its centre of mass at r_i along its axis and principal inertias
J_Xi (own axis), J_Yi (perpendicular, in the arm's plane), J_Zi (joint axis). Its angular
velocity in its own frame is (θ1' sin θ_a, −θ_a', θ1' cos θ_a) with θ_a = θ2 for link 2 and
θ2 + θ3 for link 3. Kinetic energy T = ½ q̇ᵀ M(q) q̇ gives

    M11 = J_Y1 + J_X2 s2² + J_Y2 c2² + m2 r2² c2² + J_X3 s23² + J_Y3 c23² + m3 (l2 c2 + r3 c23)²
    M22 = J_Z2 + J_Z3 + m2 r2² + m3 (l2² + r3² + 2 l2 r3 c3)
    M23 = J_Z3 + m3 (r3² + l2 r3 c3),   M33 = J_Z3 + m3 r3²,   M12 = M13 = 0

— with J_X = 0 and r = l/2 these are the paper's d111, d222, d332, d333. The velocity-product
terms are h_i = Σ_jk Γ_ijk q̇_j q̇_k with the Christoffel symbols Γ_ijk = ½(∂_k M_ij + ∂_j M_ik −
∂_i M_jk), and with d121 = −½ ∂M11/∂θ2, d131 = −½ ∂M11/∂θ3, d232 = −½ ∂M22/∂θ3 they read

    h1 = −2 d121 θ1'θ2' − 2 d131 θ1'θ3'                       (the form of eq. 1)
    h2 = +d121 θ1'² − 2 d232 θ2'θ3' − d232 θ3'²                (eq. 2 prints the opposite signs)
    h3 = +d131 θ1'² + d232 θ2'²                                (eq. 3 prints −d131 θ1'², no θ2'²)

Gravity G = ∂V/∂q with V = g [m2 r2 s2 + m3 (l2 s2 + r3 s23)]: G2 = M2st, G3 = M3st as printed.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim.choices import DEFAULT_EQUATIONS, EQUATIONS, Equations
from agrosim.model import ArmParameters
from agrosim.physics.jets import Jet, sin_cos, stack

Array = NDArray[np.float64]


def trig(q: Array) -> tuple[Array, ...]:
    """(s2, c2, s3, c3, s23, c23) of joint angles (..., 3)."""
    t2, t3 = q[..., 1], q[..., 2]
    return np.sin(t2), np.cos(t2), np.sin(t3), np.cos(t3), np.sin(t2 + t3), np.cos(t2 + t3)


def mass_matrix(arm: ArmParameters, q: ArrayLike) -> Array:
    """Joint-space inertia matrix M(q), (..., 3, 3) in [kg·m²] (derivation in the module doc)."""
    q = np.asarray(q, dtype=float)
    s2, c2, _s3, c3, s23, c23 = trig(q)
    m2, m3, l2, r2, r3 = arm.m2, arm.m3, arm.l2, arm.r2, arm.r3
    M = np.zeros((*q.shape[:-1], 3, 3))
    M[..., 0, 0] = (
        arm.J_Y1
        + arm.J_X2 * s2**2
        + arm.J_Y2 * c2**2
        + m2 * r2**2 * c2**2
        + arm.J_X3 * s23**2
        + arm.J_Y3 * c23**2
        + m3 * (l2 * c2 + r3 * c23) ** 2
    )
    M[..., 1, 1] = arm.J_Z2 + arm.J_Z3 + m2 * r2**2 + m3 * (l2**2 + r3**2 + 2 * l2 * r3 * c3)
    M[..., 1, 2] = M[..., 2, 1] = arm.J_Z3 + m3 * (r3**2 + l2 * r3 * c3)
    M[..., 2, 2] = arm.J_Z3 + m3 * r3**2
    return M


def mass_matrix_derivative(arm: ArmParameters, q: ArrayLike) -> Array:
    """∂M/∂q_k, (..., 3, 3, 3) with the last axis k, in [kg·m²/rad]."""
    q = np.asarray(q, dtype=float)
    s2, c2, s3, _c3, s23, c23 = trig(q)
    m2, m3, l2, r2, r3 = arm.m2, arm.m3, arm.l2, arm.r2, arm.r3
    rho = l2 * c2 + r3 * c23
    dM = np.zeros((*q.shape[:-1], 3, 3, 3))
    dM[..., 0, 0, 1] = (
        2 * s2 * c2 * (arm.J_X2 - arm.J_Y2 - m2 * r2**2)
        + 2 * s23 * c23 * (arm.J_X3 - arm.J_Y3)
        - 2 * m3 * rho * (l2 * s2 + r3 * s23)
    )
    dM[..., 0, 0, 2] = 2 * s23 * c23 * (arm.J_X3 - arm.J_Y3) - 2 * m3 * rho * r3 * s23
    dM[..., 1, 1, 2] = -2 * m3 * l2 * r3 * s3
    dM[..., 1, 2, 2] = dM[..., 2, 1, 2] = -m3 * l2 * r3 * s3
    return dM


def christoffel(arm: ArmParameters, q: ArrayLike) -> Array:
    """Christoffel symbols of the first kind Γ_ijk = ½(∂_k M_ij + ∂_j M_ik − ∂_i M_jk).

    Returns:
        (..., 3, 3, 3), indices (i, j, k), in [kg·m²/rad]; h_i = Σ_jk Γ_ijk q̇_j q̇_k.
    """
    dM = mass_matrix_derivative(arm, q)
    # dM[..., a, b, c] = ∂M_ab/∂q_c
    return 0.5 * (dM + np.swapaxes(dM, -1, -2) - np.moveaxis(dM, -1, -3))


def velocity_terms(arm: ArmParameters, q: ArrayLike, qd: ArrayLike) -> Array:
    """Coriolis and centrifugal torques h(q, q̇), (..., 3) in [N·m]."""
    qd = np.asarray(qd, dtype=float)
    return np.einsum("...ijk,...j,...k->...i", christoffel(arm, q), qd, qd)


def gravity(arm: ArmParameters, q: ArrayLike) -> Array:
    """Gravity torques G(q) = ∂V/∂q, (..., 3) in [N·m] (= M_ist of eqs 2–3)."""
    q = np.asarray(q, dtype=float)
    _s2, c2, _s3, _c3, _s23, c23 = trig(q)
    G = np.zeros(q.shape)
    G[..., 1] = arm.g * (arm.m2 * arm.r2 * c2 + arm.m3 * (arm.l2 * c2 + arm.r3 * c23))
    G[..., 2] = arm.g * arm.m3 * arm.r3 * c23
    return G


def gravity_jacobian(arm: ArmParameters, q: ArrayLike) -> Array:
    """∂G/∂q, (..., 3, 3) in [N·m/rad]; used by the static-equilibrium Newton solve."""
    q = np.asarray(q, dtype=float)
    s2, _c2, _s3, _c3, s23, _c23 = trig(q)
    dG = np.zeros((*q.shape, 3))
    dG[..., 1, 1] = -arm.g * (arm.m2 * arm.r2 * s2 + arm.m3 * (arm.l2 * s2 + arm.r3 * s23))
    dG[..., 1, 2] = dG[..., 2, 1] = dG[..., 2, 2] = -arm.g * arm.m3 * arm.r3 * s23
    return dG


def terms(
    arm: ArmParameters,
    q: ArrayLike,
    qd: ArrayLike,
    equations: Equations = DEFAULT_EQUATIONS,
) -> tuple[Array, Array, Array]:
    """M(q), h(q, q̇), G(q) of the chosen equations of motion (see :func:`printed_terms`)."""
    if equations == "printed":
        from agrosim.physics.printed import printed_terms

        return printed_terms(arm, q, qd)
    EQUATIONS.check(equations)
    return mass_matrix(arm, q), velocity_terms(arm, q, qd), gravity(arm, q)


def inverse_dynamics(
    arm: ArmParameters,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    equations: Equations = DEFAULT_EQUATIONS,
) -> Array:
    """Joint torques τ = M q̈ + h + G, (..., 3) in [N·m]."""
    M, h, G = terms(arm, q, qd, equations)
    return np.einsum("...ij,...j->...i", M, np.asarray(qdd, dtype=float)) + h + G


def inverse_dynamics_jet(arm: ArmParameters, q: Jet) -> Jet:
    """Jet of τ = M q̈ + h + G [N·m] along a joint jet ``q`` (batch (..., 3), order K ≥ 2).

    The closed forms of :func:`mass_matrix`, :func:`mass_matrix_derivative` (through the
    Christoffel symbols) and :func:`gravity`, evaluated in Taylor arithmetic
    (:mod:`agrosim.physics.jets`), so that the result carries the exact time derivatives
    τ, τ̇, …, τ^(K−2) along the motion (q̈ consumes two orders). Order 0 equals
    :func:`inverse_dynamics` and ``pinocchio.rnea`` (tests); the elastic-joint feedforward needs
    τ̇ and τ̈.

    Returns:
        Jet of order K − 2 with batch (..., 3).
    """
    K = q.order
    if K < 2:
        raise ValueError("the joint jet must have order >= 2 (τ needs q̈)")
    qd, qdd = q.dt(), q.dt().dt()
    q, qd = q.truncate(K - 2), qd.truncate(K - 2)
    s2, c2 = sin_cos(q[..., 1])
    s3, c3 = sin_cos(q[..., 2])
    s23, c23 = sin_cos(q[..., 1] + q[..., 2])
    m2, m3, l2, r2, r3 = arm.m2, arm.m3, arm.l2, arm.r2, arm.r3
    rho = l2 * c2 + r3 * c23
    M11 = (
        arm.J_Y1
        + arm.J_X2 * s2 * s2
        + arm.J_Y2 * c2 * c2
        + m2 * r2**2 * c2 * c2
        + arm.J_X3 * s23 * s23
        + arm.J_Y3 * c23 * c23
        + m3 * rho * rho
    )
    M22 = arm.J_Z2 + arm.J_Z3 + m2 * r2**2 + m3 * (l2**2 + r3**2) + 2 * m3 * l2 * r3 * c3
    M23 = arm.J_Z3 + m3 * r3**2 + m3 * l2 * r3 * c3
    M33 = arm.J_Z3 + m3 * r3**2
    # The nonzero ∂M_ab/∂q_c of mass_matrix_derivative, keyed (a, b, c).
    dM = {
        (0, 0, 1): 2 * s2 * c2 * (arm.J_X2 - arm.J_Y2 - m2 * r2**2)
        + 2 * s23 * c23 * (arm.J_X3 - arm.J_Y3)
        - 2 * m3 * rho * (l2 * s2 + r3 * s23),
        (0, 0, 2): 2 * s23 * c23 * (arm.J_X3 - arm.J_Y3) - 2 * m3 * rho * r3 * s23,
        (1, 1, 2): -2 * m3 * l2 * r3 * s3,
        (1, 2, 2): -m3 * l2 * r3 * s3,
        (2, 1, 2): -m3 * l2 * r3 * s3,
    }
    w = [qd[..., i] for i in range(3)]
    h = [0 * w[0] for _ in range(3)]
    for i in range(3):
        for j in range(3):
            for k in range(3):  # Γ_ijk = ½(∂_k M_ij + ∂_j M_ik − ∂_i M_jk)
                parts = [
                    (dM.get((i, j, k)), 0.5),
                    (dM.get((i, k, j)), 0.5),
                    (dM.get((j, k, i)), -0.5),
                ]
                for d, f in parts:
                    if d is not None:
                        h[i] = h[i] + f * d * w[j] * w[k]
    a = [qdd[..., i] for i in range(3)]
    g = arm.g
    G2 = g * (m2 * r2 * c2 + m3 * (l2 * c2 + r3 * c23))
    G3 = g * m3 * r3 * c23
    tau1 = M11 * a[0] + h[0]
    tau2 = M22 * a[1] + M23 * a[2] + h[1] + G2
    tau3 = M23 * a[1] + M33 * a[2] + h[2] + G3
    return stack([tau1, tau2, tau3], axis=-1)

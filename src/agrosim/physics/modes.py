"""Linearised vibration modes of the compliant RRR arm: a quadratic eigenvalue problem.

Small motions δq about a rest pose obey M δq̈ + C δq̇ + K δq = 0. Seeking δq = φ e^{λt} gives the
quadratic eigenvalue problem (QEP) (λ² M + λ C + K) φ = 0, solved here by its first companion
linearisation (Tisseur & Meerbergen, "The quadratic eigenvalue problem", SIAM Review 43(2),
2001, §3.4): the generalised eigenproblem

    [[0, I], [−K, −C]] z = λ [[I, 0], [0, M]] z,    z = (φ, λ φ),

handed to ``scipy.linalg.eig`` (LAPACK's QZ). Each eigenvalue λ of a stable mode gives the
natural frequency ω_n = |λ| [rad/s], the damping ratio ζ = −Re λ / |λ| and the damped frequency
ω_d = Im λ = ω_n √(1 − ζ²), the textbook relations of λ = −ζω_n ± iω_n√(1 − ζ²) (e.g. Inman,
*Engineering Vibration*, §1.3).

The paper's drive (one Kelvin–Voigt element per joint, :mod:`agrosim.physics.drives`) is
linearised at rest at the static equilibrium q* of a held command: M = M(q*),
K = diag(k) + ∂G/∂q(q*), C = diag(c).

*Damper readings.* "relative" τ = k(θ_c − θ) + c(θ̇_c − θ̇) and "absolute" τ = k(θ_c − θ) − cθ̇
differ only by the term c θ̇_c, which depends on the command alone. Their Jacobians are equal:
∂τ/∂θ = −diag(k), ∂τ/∂θ̇ = −diag(c) in both. So the readings can differ only through the
reference state one linearises about; at rest with a held command θ̇_c = 0, the two torques are
the same function of (θ, θ̇), the equilibria coincide (k(θ_c − θ*) = G(θ*)) and so do M, C and
K: the modes are identical. The functions still take the reading, validate it and document that
it has no effect at rest.

*The two-inertia drive* (Spong, "Modeling and control of elastic joint robots", J. Dyn. Sys.
Meas. Control 109(4), 1987): a rotor of inertia B (reflected to the link side) drives the link
through a transmission spring k with damper c_t; a bearing damper c_b acts between link and
ground; the motor runs a PD loop K_p, K_d on its own angle θ. Per joint (diagonal matrices),
link angles q, motor angles θ:

    M(q) q̈ + h(q, q̇) + G(q) = k(θ − q) + c_t(θ̇ − q̇) − c_b q̇                 (link)
    B θ̈ + k(θ − q) + c_t(θ̇ − q̇) = τ_m,  τ_m = K_p(θ_cmd − θ) + K_d(θ̇_cmd − θ̇)  (motor)

(the motor torque limit is not active in small motions about rest, so it drops out here).
:func:`two_inertia_matrices` linearises it at rest; the paper's drive is its limit of a motor
locked to the command (K_p → ∞), with c = c_t + c_b read as the ``absolute`` damper.

Everything here is a pure function of numpy arrays and :class:`~agrosim.model.ArmParameters`.
Modes along a path take arrays of held commands (:func:`modes_at`); the studies layer turns a
path or a workspace slice into such arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from agrosim.choices import DAMPER, DEFAULT_DAMPER, DamperReading
from agrosim.model import ArmParameters
from agrosim.physics.dynamics import gravity, gravity_jacobian, mass_matrix
from agrosim.physics.equilibrium import static_equilibrium

Array = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

REAL_EIGENVALUE_TOL = 1e-9
"""|Im λ| / |λ| below which an eigenvalue counts as real (an overdamped mode). QZ returns the
eigenvalues of these well-scaled 6×6 / 12×12 pencils to ~1e-14 relative, so this is far above
rounding and far below any physical damped frequency (Im λ/|λ| = √(1 − ζ²))."""


@dataclass(frozen=True)
class Mode:
    """One mode of M δq̈ + C δq̇ + K δq = 0: its eigenvalue, frequencies, damping and shape."""

    eigenvalue: complex
    """λ [1/s]; for an underdamped mode the one with Im λ > 0 of the conjugate pair."""
    omega_n_rad_s: float
    """Natural frequency ω_n = |λ| [rad/s]."""
    zeta: float
    """Damping ratio ζ = −Re λ / |λ| [1] (exactly 1 for a real, overdamped eigenvalue)."""
    shape: ComplexArray
    """Mode shape φ (n,), unit 2-norm, its largest-magnitude entry real and positive."""
    overdamped: bool
    """λ is real: the motion decays without oscillating (ω_d = 0)."""

    @property
    def f_n_hz(self) -> float:
        """Natural frequency f_n = ω_n / 2π [Hz]."""
        return self.omega_n_rad_s / (2 * np.pi)

    @property
    def omega_d_rad_s(self) -> float:
        """Damped angular frequency ω_d = Im λ [rad/s] (0 if overdamped)."""
        return 0.0 if self.overdamped else float(self.eigenvalue.imag)

    @property
    def f_d_hz(self) -> float:
        """Damped frequency f_d = Im λ / 2π [Hz] (0 if overdamped)."""
        return self.omega_d_rad_s / (2 * np.pi)

    @property
    def decay_per_s(self) -> float:
        """Decay rate σ = −Re λ = ζ ω_n [1/s]."""
        return float(-self.eigenvalue.real)


def _normalise(phi: ComplexArray) -> ComplexArray:
    phi = phi / np.linalg.norm(phi)
    j = int(np.argmax(np.abs(phi)))
    phi = phi * (np.conj(phi[j]) / np.abs(phi[j]))
    phi[j] = abs(phi[j])  # exactly real and positive (the rotation leaves ~1e-18 imaginary)
    return phi


def quadratic_modes(M: ArrayLike, C: ArrayLike, K: ArrayLike) -> tuple[Mode, ...]:
    """Modes of M δq̈ + C δq̇ + K δq = 0 by companion linearisation, sorted by ω_n.

    The pencil is the first companion form of Tisseur & Meerbergen (2001), eq. (3.6): with
    z = (φ, λφ), [[0, I], [−K, −C]] z = λ [[I, 0], [0, M]] z, applied to the Fan–Lin–Van Dooren
    scaled matrices (see the code) so that each eigenpair has a QEP backward error at rounding
    level. Of each complex-conjugate pair only
    the eigenvalue with Im λ > 0 is kept; every real eigenvalue is kept as its own overdamped
    "mode" (ω_n = |λ|, ζ = 1, ω_d = 0), since in several degrees of freedom real roots cannot in
    general be paired into one second-order mode.

    Args:
        M: Mass matrix (n, n), symmetric positive definite [kg·m²] (or [kg]).
        C: Damping matrix (n, n) [N·m·s/rad].
        K: Stiffness matrix (n, n) [N·m/rad].

    Returns:
        The n modes (more if some are overdamped), sorted by natural frequency, then by ζ.

    Raises:
        ValueError: the matrices are not square of one size, or M is singular (infinite λ).
    """
    M, C, K = (np.asarray(a, dtype=float) for a in (M, C, K))
    n = M.shape[0]
    if any(a.shape != (n, n) for a in (M, C, K)):
        raise ValueError(f"M, C, K must be square and of one size; got {M.shape, C.shape, K.shape}")
    # Fan–Lin–Van Dooren scaling λ = γμ, (γ²δ M, γδ C, δ K) with γ = √(‖K‖/‖M‖),
    # δ = 2/(‖K‖ + γ‖C‖): makes the linearisation's backward error that of the QEP (Fan, Lin &
    # Van Dooren, SIAM J. Matrix Anal. Appl. 26(1), 2004; Higham, Mackey & Tisseur 2006).
    nm, nc, nk = (float(np.linalg.norm(a, 2)) for a in (M, C, K))
    gamma = np.sqrt(nk / nm) if nk > 0 and nm > 0 else 1.0
    delta = 2.0 / (nk + gamma * nc) if nk + gamma * nc > 0 else 1.0
    Ms, Cs, Ks = gamma**2 * delta * M, gamma * delta * C, delta * K
    eye, zero = np.eye(n), np.zeros((n, n))
    A = np.block([[zero, eye], [-Ks, -Cs]])
    B = np.block([[eye, zero], [zero, Ms]])
    mu, Z = scipy.linalg.eig(A, B)
    lam = gamma * mu
    if not np.all(np.isfinite(lam)):
        raise ValueError("the QEP has infinite eigenvalues: M is singular")
    modes = []
    for i, value in enumerate(lam):
        real = abs(value.imag) <= REAL_EIGENVALUE_TOL * abs(value)
        if not real and value.imag < 0:
            continue  # the conjugate of a kept eigenvalue
        value = complex(value.real, 0.0) if real else complex(value)
        wn = abs(value)
        zeta = -value.real / wn if wn > 0 else 1.0
        modes.append(Mode(value, float(wn), float(zeta), _normalise(Z[:n, i]), bool(real)))
    return tuple(sorted(modes, key=lambda m: (m.omega_n_rad_s, m.zeta)))


def qep_residual(M: ArrayLike, C: ArrayLike, K: ArrayLike, mode: Mode) -> float:
    """Relative backward error ‖(λ²M + λC + K)φ‖ / ((|λ|²‖M‖ + |λ|‖C‖ + ‖K‖)‖φ‖) [1].

    The normwise backward error of an approximate QEP eigenpair (Tisseur, "Backward error and
    condition of polynomial eigenvalue problems", Linear Algebra Appl. 309, 2000, Thm 1).
    """
    M, C, K = (np.asarray(a, dtype=float) for a in (M, C, K))
    lam, phi = mode.eigenvalue, mode.shape
    r = (lam**2 * M + lam * C + K) @ phi
    scale = abs(lam) ** 2 * np.linalg.norm(M, 2) + abs(lam) * np.linalg.norm(C, 2)
    return float(np.linalg.norm(r) / ((scale + np.linalg.norm(K, 2)) * np.linalg.norm(phi)))


# --- The paper's drive ---------------------------------------------------------------------------


def _drive(arm: ArmParameters, stiffness: ArrayLike | None, damping: ArrayLike | None):
    k_given = arm.stiffness_nm_per_rad if stiffness is None else stiffness
    c_given = arm.damping_nms_per_rad if damping is None else damping
    k = np.broadcast_to(np.asarray(k_given, float), (3,))
    c = np.broadcast_to(np.asarray(c_given, float), (3,))
    return k.copy(), c.copy()


def paper_drive_matrices(
    arm: ArmParameters,
    q_cmd: ArrayLike,
    stiffness: ArrayLike | None = None,
    damping: ArrayLike | None = None,
    reading: DamperReading = DEFAULT_DAMPER,
) -> tuple[Array, Array, Array, Array]:
    """Rest equilibrium and linearisation of the arm with the paper's drives, command held.

    The drive torque linearised at rest is δτ = −diag(k) δq − diag(c) δq̇ for *both* readings
    (see the module doc), so M δq̈ + C δq̇ + K δq = 0 with M = M(q*), C = diag(c),
    K = diag(k) + ∂G/∂q(q*) — the Jacobian of G(q) + k(q − q_cmd) at the equilibrium q* where
    k(q_cmd − q*) = G(q*) (:func:`agrosim.physics.equilibrium.static_equilibrium`). The velocity
    terms h(q, q̇) are quadratic in q̇ and drop out at rest.

    Args:
        arm: Arm parameters.
        q_cmd: Held command (3,) [rad].
        stiffness: k per joint [N·m/rad]; default the arm's.
        damping: c per joint [N·m·s/rad]; default the arm's.
        reading: ``relative`` or ``absolute``; validated, no effect at rest (module doc).

    Returns:
        (q* (3,) [rad], M (3, 3) [kg·m²], C (3, 3) [N·m·s/rad], K (3, 3) [N·m/rad]).
    """
    DAMPER.check(reading)
    k, c = _drive(arm, stiffness, damping)
    q_eq = static_equilibrium(arm, np.asarray(q_cmd, dtype=float), k)
    M = mass_matrix(arm, q_eq)
    K = np.diag(k) + gravity_jacobian(arm, q_eq)
    return q_eq, M, np.diag(c), K


def paper_drive_modes(
    arm: ArmParameters,
    q_cmd: ArrayLike,
    stiffness: ArrayLike | None = None,
    damping: ArrayLike | None = None,
    reading: DamperReading = DEFAULT_DAMPER,
) -> tuple[Mode, ...]:
    """Modes of the arm with the paper's drives at rest at the equilibrium of ``q_cmd`` [rad].

    See :func:`paper_drive_matrices` for the matrices and their sources.
    """
    _, M, C, K = paper_drive_matrices(arm, q_cmd, stiffness, damping, reading)
    return quadratic_modes(M, C, K)


JOINT_LABELS = ("θ1", "θ2", "θ3")
"""Names of the paper drive's coordinates in mode-shape summaries (the two-inertia drive's are
these and the motor angles ``m1``, ``m2``, ``m3``)."""
SHAPE_SHOWN = 0.05
"""Smallest |φ_j| (of a unit shape) a mode-shape summary lists."""


def shape_summary(mode: Mode) -> str:
    """The mode shape in words: its coordinates with |φ_j| ≥ :data:`SHAPE_SHOWN`, largest first.

    Each with the real part of φ_j, the largest entry being real and positive, so that signs
    say which coordinates swing together (``θ2 +0.980, θ3 +0.198``); a shape with imaginary
    parts above :data:`SHAPE_SHOWN` (non-proportional damping: the joints are out of phase) says
    so.
    """
    labels = JOINT_LABELS if mode.shape.size == 3 else (*JOINT_LABELS, "m1", "m2", "m3")
    order = np.argsort(-np.abs(mode.shape))
    parts = [
        f"{labels[j]} {mode.shape[j].real:+.3f}" for j in order if abs(mode.shape[j]) >= SHAPE_SHOWN
    ]
    phase = " (out of phase)" if np.max(np.abs(mode.shape.imag)) >= SHAPE_SHOWN else ""
    return ", ".join(parts) + phase


def underdamped(modes: tuple[Mode, ...]) -> tuple[Mode, ...]:
    """The oscillating modes (Im λ > 0) of ``modes``, lowest natural frequency first."""
    return tuple(m for m in modes if not m.overdamped)


# --- Modes at many poses -------------------------------------------------------------------------


@dataclass(frozen=True)
class ModeTable:
    """Frozen-pose modes at n held commands: one row per pose, one column per mode (by ω_n).

    A pose with an overdamped (real) root has more "modes" than one without; rows are padded
    with NaN to the widest. Mode order follows ω_n, so along a path two columns may swap
    physical modes where their frequencies cross: :attr:`azimuthal` tells the joint-1 swing
    apart.
    """

    q_cmd: Array
    """Held commands (n, 3) [rad]."""
    q_eq: Array
    """Static equilibria (n, 3) [rad]."""
    f_n_hz: Array
    """Natural frequencies (n, m) [Hz]."""
    zeta: Array
    """Damping ratios (n, m) [1]."""
    f_d_hz: Array
    """Damped frequencies (n, m) [Hz] (0 for an overdamped root)."""
    azimuthal: NDArray[np.bool_]
    """(n, m): the mode is the joint-1 swing (|φ1| > 0.5 of its unit shape)."""


def modes_at(
    arm: ArmParameters,
    q_cmd: ArrayLike,
    stiffness: ArrayLike | None = None,
    damping: ArrayLike | None = None,
) -> ModeTable:
    """Modes of the arm with the paper's drives held at each of n commands (n, 3) [rad].

    Each row is :func:`paper_drive_matrices` then :func:`quadratic_modes`: the frozen-pose
    linearisation, the velocity terms of a moving arm ignored. The equilibria are solved for all
    poses at once.

    Args:
        arm: Arm parameters.
        q_cmd: Held commands (n, 3) [rad].
        stiffness: k per joint [N·m/rad]; default the arm's.
        damping: c per joint [N·m·s/rad]; default the arm's.
    """
    q_cmd = np.atleast_2d(np.asarray(q_cmd, dtype=float))
    k, c = _drive(arm, stiffness, damping)
    q_eq = static_equilibrium(arm, q_cmd, k)
    M = mass_matrix(arm, q_eq)
    K = np.diag(k) + gravity_jacobian(arm, q_eq)
    C = np.diag(c)
    rows = []
    for i in range(q_cmd.shape[0]):
        modes = quadratic_modes(M[i], C, K[i])
        rows.append([(m.f_n_hz, m.zeta, m.f_d_hz, float(abs(m.shape[0]) > 0.5)) for m in modes])
    width = max(len(r) for r in rows)
    rows = [r + [(np.nan, np.nan, np.nan, 0.0)] * (width - len(r)) for r in rows]
    data = np.array(rows, dtype=float).reshape(len(rows), width, 4)
    return ModeTable(q_cmd, q_eq, data[..., 0], data[..., 1], data[..., 2], data[..., 3] > 0.5)


# --- The two-inertia drive -----------------------------------------------------------------------


def _per_joint(value: ArrayLike) -> Array:
    return np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()


def two_inertia_equilibrium(
    arm: ArmParameters,
    q_cmd: ArrayLike,
    stiffness: ArrayLike,
    kp: ArrayLike,
    feedback_gain: float = 0.0,
) -> tuple[Array, Array]:
    """Link and motor angles (q*, θ*) at rest under gravity with the motor commanded ``q_cmd``.

    At rest every damper and the derivative gain are idle, so k(θ − q) = G(q) (link) and
    K_p(θ_cmd − θ − γq) = k(θ − q) (motor; γ the link-side feedback gain, 0 without it).
    Eliminating θ = q + G(q)/k: K_p((1 + γ)(θ_cmd/(1 + γ) − q) − G/k) = G, i.e. the transmission
    and the position loop are springs in series, k_s = k K_p (1 + γ) / (k + K_p), holding the link
    at a command θ_cmd/(1 + γ): k_s(θ_cmd/(1 + γ) − q) = G(q) — the paper-drive equilibrium with
    stiffness k_s — and then θ = q + G(q)/k. (Without feedback, k_s = k K_p / (k + K_p).)

    Args:
        arm: Arm parameters.
        q_cmd: Motor command (3,) [rad].
        stiffness: Transmission stiffness k per joint [N·m/rad].
        kp: Motor position gain K_p per joint [N·m/rad].
        feedback_gain: γ of link-side feedback [1].

    Returns:
        (q* (3,) [rad], θ* (3,) [rad]).
    """
    k, kp_, g = _per_joint(stiffness), _per_joint(kp), float(feedback_gain)
    k_s = k * kp_ * (1 + g) / (k + kp_)
    q = static_equilibrium(arm, np.asarray(q_cmd, dtype=float) / (1 + g), k_s)
    return q, q + gravity(arm, q) / k


def two_inertia_matrices(
    arm: ArmParameters,
    q_cmd: ArrayLike,
    rotor_inertia: ArrayLike,
    stiffness: ArrayLike,
    transmission_damping: ArrayLike,
    bearing_damping: ArrayLike,
    kp: ArrayLike,
    kd: ArrayLike,
    feedback_gain: float = 0.0,
) -> tuple[Array, Array, Array, Array, Array]:
    """Rest equilibrium and 6-DOF linearisation of the two-inertia drive (module doc), held.

    Linearised at rest in x = (δq, δθ) (h is quadratic in q̇ and drops out; ∂M/∂q · q̈ vanishes
    with q̈ = 0; the command is held, θ̇_cmd = 0), M6 δẍ + C6 δẋ + K6 δx = 0 with

        M6 = [[M(q*), 0], [0, B]]
        C6 = [[c_t + c_b, −c_t], [−c_t + γK_d, c_t + K_d]]
        K6 = [[k + ∂G/∂q(q*), −k], [−k + γK_p, k + K_p]]

    γ is the gain of link-side feedback on the motor command (the ``feedback`` compensation,
    :mod:`agrosim.physics.two_inertia`: τ_m = K_p(θ_cmd − θ − γq) + K_d(θ̇_cmd − θ̇ − γq̇) + τ_ff);
    with γ > 0 the matrices are not symmetric.

    Every argument but ``arm`` and ``q_cmd`` is a per-joint value: a scalar, a 3-tuple or a (3,)
    array, so that any drive description can pass its fields.

    Args:
        arm: Arm parameters.
        q_cmd: Held motor command (3,) [rad].
        rotor_inertia: B, reflected to the link side [kg·m²].
        stiffness: Transmission stiffness k [N·m/rad].
        transmission_damping: c_t, in parallel with k [N·m·s/rad].
        bearing_damping: c_b, link to ground [N·m·s/rad].
        kp: Motor position gain K_p [N·m/rad].
        kd: Motor velocity gain K_d [N·m·s/rad].
        feedback_gain: γ of link-side feedback [1] (0: none).

    Returns:
        (q* (3,), θ* (3,) [rad], M6 [kg·m²], C6 [N·m·s/rad], K6 [N·m/rad], each (6, 6)).
    """
    B, k, ct, cb, kp_, kd_ = (
        _per_joint(v)
        for v in (rotor_inertia, stiffness, transmission_damping, bearing_damping, kp, kd)
    )
    g = float(feedback_gain)
    q, theta = two_inertia_equilibrium(arm, q_cmd, k, kp_, g)
    M6, C6, K6 = two_inertia_pencil(arm, q, B, k, ct, cb, kp_, kd_, g)
    return q, theta, M6, C6, K6


def two_inertia_pencil(
    arm: ArmParameters,
    q: ArrayLike,
    rotor_inertia: ArrayLike,
    stiffness: ArrayLike,
    transmission_damping: ArrayLike,
    bearing_damping: ArrayLike,
    kp: ArrayLike,
    kd: ArrayLike,
    feedback_gain: float = 0.0,
) -> tuple[Array, Array, Array]:
    """(M6, C6, K6) of :func:`two_inertia_matrices` at the link angles ``q`` (3,) [rad].

    For a pose that is not an equilibrium (the arm cannot rest there) this is the linearisation
    with the link held at ``q``; the arguments are those of :func:`two_inertia_matrices`.
    """
    B, k, ct, cb, kp_, kd_ = (
        _per_joint(v)
        for v in (rotor_inertia, stiffness, transmission_damping, bearing_damping, kp, kd)
    )
    g = float(feedback_gain)
    q = np.asarray(q, dtype=float)
    zero = np.zeros((3, 3))
    M6 = np.block([[mass_matrix(arm, q), zero], [zero, np.diag(B)]])
    C6 = np.block([[np.diag(ct + cb), -np.diag(ct)], [np.diag(g * kd_ - ct), np.diag(ct + kd_)]])
    K6 = np.block(
        [
            [np.diag(k) + gravity_jacobian(arm, q), -np.diag(k)],
            [np.diag(g * kp_ - k), np.diag(k + kp_)],
        ]
    )
    return M6, C6, K6


def two_inertia_modes(
    arm: ArmParameters,
    q_cmd: ArrayLike,
    rotor_inertia: ArrayLike,
    stiffness: ArrayLike,
    transmission_damping: ArrayLike,
    bearing_damping: ArrayLike,
    kp: ArrayLike,
    kd: ArrayLike,
    feedback_gain: float = 0.0,
) -> tuple[Mode, ...]:
    """Modes of the two-inertia drive at rest at the equilibrium of ``q_cmd`` [rad].

    Shapes are 6-vectors (δq1..3, δθ1..3): link and motor modes together. The arguments are
    those of :func:`two_inertia_matrices`.
    """
    _, _, M6, C6, K6 = two_inertia_matrices(
        arm,
        q_cmd,
        rotor_inertia,
        stiffness,
        transmission_damping,
        bearing_damping,
        kp,
        kd,
        feedback_gain,
    )
    return quadratic_modes(M6, C6, K6)

"""The arm's linearised modes and static deflection along a commanded straight path.

Before integrating, an engine must know how fast the plant can move: an explicit step h is
accurate only while h·|λ| is small for every eigenvalue λ of the linearised arm, and an adaptive
solver needs about |λ| T steps for a run of length T. Here the arm with the plan's drive is
linearised at rest at :data:`~agrosim.choices.PATH_MODE_SAMPLES` poses along the commanded line
(IK of equally spaced points, both ends included), each held at its static equilibrium with the
matrices of :func:`agrosim.physics.modes.paper_drive_matrices` (M(q*), C = diag(c),
K = diag(k) + ∂G/∂q(q*)). The fastest eigenvalue over all poses, from
:func:`agrosim.physics.modes.quadratic_modes`, bounds the step; a cheap upper bound on it
(:func:`rate_bound`) is tried first, so that the paper's arm needs no eigenvalue problem (and no
scipy) at all. Where the arm has no equilibrium, or K is not positive definite (the drives are
softer than gravity's negative stiffness), it cannot rest; the distance between P undeflected
(at the command) and P at rest (at the equilibrium) is the static deflection.

The linearisation is at rest: the velocity terms h(q, q̇), quadratic in q̇, drop out. Along this
arm's paths they change the drive stiffness by less than 1 % (m l² θ̇² ≈ 200 N·m/rad at 2π rad/s,
against k = 25 000 N·m/rad); the engines' step criteria keep a margin far larger than that.
Only the line's geometry, the plant and the drive matter (not the speed profile), so the result
is cached on them: a sweep over speeds computes it once.

*A two-inertia drive* adds the motors' own modes: the plant is linearised in (δq, δθ) with the
6-DOF matrices of :func:`agrosim.physics.modes.two_inertia_matrices` (link-side feedback γ
included) at the rest of the uncompensated command θ_cmd = (1 + γ) q_r, so that a stiff motor
loop (large K_p / B) sets the step as it sets the fastest |λ|. With γ > 0 the matrices are not
symmetric and the rest is judged stable from the eigenvalues of the first-order system. Where the
motors cannot hold the arm statically (|G| > τ_max) that is reported too.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from agrosim.choices import (
    DAMPER,
    DEFAULT_DAMPER,
    DEFLECTION_WARNING_FRACTION,
    PATH_MODE_SAMPLES,
    Branch,
    DamperReading,
)
from agrosim.errors import SimulationError
from agrosim.model import ArmParameters
from agrosim.physics.dynamics import gravity, gravity_jacobian, mass_matrix
from agrosim.physics.equilibrium import static_equilibrium
from agrosim.physics.kinematics import format_point, forward, inverse

if TYPE_CHECKING:
    from agrosim.physics.modes import Mode
    from agrosim.physics.two_inertia import TwoInertiaDrive
    from agrosim.scenario.segments import ReferenceMotion

Point = tuple[float, float, float]
Array = NDArray[np.float64]


def rate_bound(M: Array, C: Array, K: Array) -> float:
    """An upper bound on |λ| for every eigenvalue of M λ² + C λ + K [1/s].

    With A = M⁻¹C, B = M⁻¹K and a unit eigenvector φ, λ²φ = −λAφ − Bφ gives
    |λ|² ≤ ‖A‖ |λ| + ‖B‖, so |λ| ≤ (‖A‖ + √(‖A‖² + 4‖B‖)) / 2 (spectral norms). For this arm it
    is within a factor 2 of the fastest |λ|, and costs no eigenvalue problem.
    """
    a = float(np.linalg.norm(np.linalg.solve(M, C), 2))
    b = float(np.linalg.norm(np.linalg.solve(M, K), 2))
    return 0.5 * (a + np.sqrt(a * a + 4.0 * b))


@dataclass(frozen=True, eq=False)
class PathModes:
    """The arm linearised at rest along a path: how fast it moves, where it cannot rest, its sag.

    The fastest mode itself (:attr:`fastest`, a quadratic eigenvalue problem solved by
    :mod:`agrosim.physics.modes`) is computed only when asked for; :attr:`rate_bound_per_s`,
    a bound on it from norms alone, clears most steps without it.
    """

    poses_m: Array
    """The commanded points P at which the arm is linearised (n, 3) [m]."""
    matrices: tuple[tuple[Array, Array, Array], ...]
    """(M, C, K) at each pose: at its static equilibrium, or at the command where it has none."""
    rate_bound_per_s: float
    """An upper bound on |λ| over every pose and mode [1/s] (:func:`rate_bound`)."""
    unstable_at_m: Point | None
    """P at the first pose without a stable equilibrium (none, or K not positive definite,
    so that a mode grows), or ``None`` [m]."""
    max_deflection_m: float
    """Largest distance between P undeflected (at the command) and P at rest [m], over the
    poses where the arm can rest."""
    deflection_at_m: Point
    """P (commanded) where that deflection is largest [m]."""
    reach_m: float
    """The arm's reach l2 + l3 [m], the scale of :attr:`max_deflection_m`."""
    torque_limited_at_m: Point | None = None
    """P at the first pose where a two-inertia drive's motors cannot hold the arm at rest
    (gravity needs more than the torque limit τ_max there), or ``None`` [m]."""

    @functools.cached_property
    def _fastest(self) -> tuple[Mode, int]:
        from agrosim.physics.modes import quadratic_modes  # scipy.linalg, only when needed

        best: tuple[Mode, int] | None = None
        for i, (M, C, K) in enumerate(self.matrices):
            for mode in quadratic_modes(M, C, K):
                if best is None or mode.omega_n_rad_s > best[0].omega_n_rad_s:
                    best = (mode, i)
        assert best is not None  # at least one pose, three modes
        return best

    @property
    def fastest(self) -> Mode:
        """The mode with the largest |λ| over every sampled pose."""
        return self._fastest[0]

    @property
    def fastest_at_m(self) -> Point:
        """P at the pose of :attr:`fastest` [m]."""
        p = self.poses_m[self._fastest[1]]
        return (float(p[0]), float(p[1]), float(p[2]))

    @property
    def fastest_rate_per_s(self) -> float:
        """|λ| of the fastest mode [1/s] (its natural frequency ω_n for an oscillating mode)."""
        return self.fastest.omega_n_rad_s

    def warnings(self, sample_period_s: float | None = None) -> list[str]:
        """One line per thing a user should know before trusting the numbers.

        With ``sample_period_s`` [s], also when the fastest mode oscillates faster than half
        the sample rate, so that maxima taken over the samples may miss its peaks.
        """
        out = []
        nyquist_hz = 0.5 / sample_period_s if sample_period_s is not None else np.inf
        if self.rate_bound_per_s / (2 * np.pi) > nyquist_hz:  # else no mode can be that fast
            mode = self.fastest
            if not mode.overdamped and mode.f_d_hz > nyquist_hz:
                out.append(
                    f"the arm's fastest mode oscillates at {mode.f_d_hz:.4g} Hz, above half the "
                    f"{2 * nyquist_hz:g} Hz sample rate: the maxima over the samples may miss "
                    "its peaks"
                )
        if self.unstable_at_m is not None:
            out.append(
                f"the arm cannot rest at P = {format_point(np.array(self.unstable_at_m))} m: "
                "it has no stable equilibrium there (the drives are softer than gravity's pull), "
                "so the results describe the arm falling"
            )
        if self.torque_limited_at_m is not None:
            out.append(
                "the motors cannot hold the arm at rest at P = "
                f"{format_point(np.array(self.torque_limited_at_m))} m: gravity needs more than "
                "their torque limit there"
            )
        if self.max_deflection_m > DEFLECTION_WARNING_FRACTION * self.reach_m:
            out.append(
                f"the drives sag {self.max_deflection_m:.3g} m under gravity at P = "
                f"{format_point(np.array(self.deflection_at_m))} m, "
                f"{100 * self.max_deflection_m / self.reach_m:.3g} % of the arm's reach "
                f"(warning above {100 * DEFLECTION_WARNING_FRACTION:g} %): far outside the "
                "small deflections the compliant-drive model describes"
            )
        return out


def path_modes(
    arm: ArmParameters,
    stiffness_nm_per_rad: tuple[float, float, float],
    damping_nms_per_rad: tuple[float, float, float],
    start_m: Point,
    end_m: Point,
    branch: Branch,
    damper: DamperReading = DEFAULT_DAMPER,
    drive: TwoInertiaDrive | None = None,
    feedback_gain: float = 0.0,
) -> PathModes:
    """Modes and static deflection of the plant ``arm`` along the line ``start_m`` → ``end_m``.

    Args:
        arm: The plant (payload merged).
        stiffness_nm_per_rad: The simulated drive's k per joint [N·m/rad] (the paper's drive).
        damping_nms_per_rad: The simulated drive's c per joint [N·m·s/rad] (the paper's drive).
        start_m: Start of the line [m].
        end_m: End of the line [m].
        branch: IK branch of the commanded poses.
        damper: Damper reading (no effect at rest, :mod:`agrosim.physics.modes`).
        drive: A two-inertia drive, linearised with its motors instead of k and c (module doc).
        feedback_gain: γ of a two-inertia drive's link-side feedback [1].

    A pose without a static equilibrium is linearised at the commanded angles instead and
    reported (:attr:`PathModes.unstable_at_m`).
    """
    return _path_modes(
        arm,
        tuple(float(x) for x in stiffness_nm_per_rad),
        tuple(float(x) for x in damping_nms_per_rad),
        tuple(float(x) for x in start_m),
        tuple(float(x) for x in end_m),
        branch,
        damper,
        drive,
        float(feedback_gain),
    )


@functools.lru_cache(maxsize=256)
def _path_modes(
    arm: ArmParameters,
    k: tuple[float, float, float],
    c: tuple[float, float, float],
    start: Point,
    end: Point,
    branch: Branch,
    damper: DamperReading,
    drive: TwoInertiaDrive | None,
    feedback_gain: float,
) -> PathModes:
    u = np.linspace(0.0, 1.0, PATH_MODE_SAMPLES)[:, None]
    p_cmd = np.asarray(start) + u * (np.subtract(end, start))
    q_cmd = inverse(arm, p_cmd, branch)
    return _modes_at(arm, k, c, p_cmd, q_cmd, damper, drive, feedback_gain)


def motion_modes(
    arm: ArmParameters,
    stiffness_nm_per_rad: tuple[float, float, float],
    damping_nms_per_rad: tuple[float, float, float],
    reference: ReferenceMotion,
    damper: DamperReading = DEFAULT_DAMPER,
    drive: TwoInertiaDrive | None = None,
    feedback_gain: float = 0.0,
) -> PathModes:
    """As :func:`path_modes`, along any reference motion (a pick cycle's segments).

    The poses are the commanded ones at :data:`~agrosim.choices.PATH_MODE_SAMPLES` equally
    spaced times over the motion and at each of its breakpoints (where its segments meet: the
    poses it stops at are among them).
    """
    t = np.unique(
        np.concatenate(
            [np.linspace(0.0, reference.duration_s, PATH_MODE_SAMPLES), reference.breakpoints_s]
        )
    )
    p_cmd, q_cmd, _, _ = reference.at(arm, t)
    k, c = stiffness_nm_per_rad, damping_nms_per_rad
    k3 = (float(k[0]), float(k[1]), float(k[2]))
    c3 = (float(c[0]), float(c[1]), float(c[2]))
    p, q = np.asarray(p_cmd), np.asarray(q_cmd)
    return _modes_at(arm, k3, c3, p, q, damper, drive, float(feedback_gain))


def _stable(M: Array, C: Array, K: Array) -> bool:
    """Whether every eigenvalue of M ẍ + C ẋ + K x = 0 has Re λ < 0 (first-order form, numpy)."""
    n = M.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    return bool(np.linalg.eigvals(A).real.max() < 0)


def _modes_at(
    arm: ArmParameters,
    k: tuple[float, float, float],
    c: tuple[float, float, float],
    p_cmd: Array,
    q_cmd: Array,
    damper: DamperReading,
    drive: TwoInertiaDrive | None = None,
    feedback_gain: float = 0.0,
) -> PathModes:
    """The modes and the sag at the commanded poses ``q_cmd`` (P at ``p_cmd``)."""
    DAMPER.check(damper)  # no effect at rest (agrosim.physics.modes)
    kk, C = np.asarray(k), np.diag(c)
    matrices = []
    unstable: int | None = None
    limited: int | None = None
    q_rest = np.full_like(q_cmd, np.nan)
    for i, q in enumerate(q_cmd):
        if drive is not None:
            M, Cm, K, q_eq, at_rest = _two_inertia_at(arm, drive, q, feedback_gain)
            if at_rest:
                q_rest[i] = q_eq
                if limited is None and np.any(np.abs(gravity(arm, q_eq)) > drive.tau_max):
                    limited = i
            elif unstable is None:
                unstable = i
            symmetric = feedback_gain == 0.0
            if unstable is None and not (
                np.linalg.eigvalsh(0.5 * (K + K.T)).min() > 0 if symmetric else _stable(M, Cm, K)
            ):
                unstable = i  # symmetric, M > 0 and C ≥ 0: stable exactly when K > 0
            matrices.append((M, Cm, K))
            continue
        # The matrices of agrosim.physics.modes.paper_drive_matrices (tests/test_steps.py):
        # M(q*), C = diag(c), K = diag(k) + ∂G/∂q(q*) at the equilibrium q* of the command.
        try:
            q_eq = static_equilibrium(arm, q, kk)
            q_rest[i] = q_eq
        except SimulationError:  # no equilibrium: the arm cannot rest here; linearise at q
            q_eq = q
            unstable = i if unstable is None else unstable
        M = mass_matrix(arm, q_eq)
        K = np.diag(kk) + gravity_jacobian(arm, q_eq)
        if unstable is None and np.linalg.eigvalsh(0.5 * (K + K.T)).min() <= 0:
            unstable = i  # with M > 0 and C ≥ 0 the rest is stable exactly when K > 0
        matrices.append((M, C, K))
    rests = np.isfinite(q_rest).all(axis=-1)
    sag = np.zeros(len(q_cmd))
    sag[rests] = np.linalg.norm(forward(arm, q_rest[rests]) - forward(arm, q_cmd[rests]), axis=-1)
    j = int(np.argmax(sag))

    def point(i: int) -> Point:
        return (float(p_cmd[i, 0]), float(p_cmd[i, 1]), float(p_cmd[i, 2]))

    return PathModes(
        poses_m=p_cmd,
        matrices=tuple(matrices),
        rate_bound_per_s=max(rate_bound(M, C, K) for M, C, K in matrices),
        unstable_at_m=None if unstable is None else point(unstable),
        max_deflection_m=float(sag[j]),
        deflection_at_m=point(j),
        reach_m=arm.l2 + arm.l3,
        torque_limited_at_m=None if limited is None else point(limited),
    )


def _two_inertia_at(
    arm: ArmParameters, drive: TwoInertiaDrive, q_ref: Array, feedback_gain: float
) -> tuple[Array, Array, Array, Array, bool]:
    """(M6, C6, K6, q*, whether the arm rests) of a two-inertia drive held at the pose q_ref.

    The command is the uncompensated one, θ_cmd = (1 + γ) q_r (module doc); where it has no
    static equilibrium the matrices are those with the link held at the command.
    """
    # scipy.linalg comes with these; a two-inertia drive's command needs scipy anyway.
    from agrosim.physics.modes import two_inertia_matrices, two_inertia_pencil

    values = (drive.B, drive.k, drive.c_t, drive.c_b, drive.kp, drive.kd, feedback_gain)
    try:
        q_eq, _, M, C, K = two_inertia_matrices(arm, (1 + feedback_gain) * q_ref, *values)
        return M, C, K, q_eq, True
    except SimulationError:  # no equilibrium: the arm cannot rest here; linearise at q_ref
        M, C, K = two_inertia_pencil(arm, q_ref, *values)
        return M, C, K, q_ref, False

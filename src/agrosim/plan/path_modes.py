"""The arm's linearised modes and static deflection along a commanded straight path.

Before integrating, an engine must know how fast the plant can move: an explicit step h is
accurate only while h·|λ| is small for every eigenvalue λ of the linearised arm, and an adaptive
solver needs about |λ| T steps for a run of length T. Here the arm with the plan's drive is
linearised at rest at :data:`~agrosim.choices.PATH_MODE_SAMPLES` poses along the commanded line
(IK of equally spaced points, both ends included), each held at its static equilibrium
(:func:`agrosim.physics.modes.paper_drive_matrices`: M(q*), C = diag(c), K = diag(k) + ∂G/∂q(q*))
and its modes found by :func:`agrosim.physics.modes.quadratic_modes`. The fastest eigenvalue over
all poses bounds the step; an eigenvalue with Re λ > 0 means the arm cannot rest there (the drives
are softer than gravity's negative stiffness); the distance between P undeflected (at the
command) and P at rest (at the equilibrium) is the static deflection.

The linearisation is at rest: the velocity terms h(q, q̇), quadratic in q̇, drop out. Along this
arm's paths they change the drive stiffness by less than 1 % (m l² θ̇² ≈ 200 N·m/rad at 2π rad/s,
against k = 25 000 N·m/rad); the engines' step criteria keep a margin far larger than that.
Only the line's geometry, the plant and the drive matter (not the speed profile), so the result
is cached on them: a sweep over speeds computes it once.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from agrosim.choices import (
    DEFAULT_DAMPER,
    DEFLECTION_WARNING_FRACTION,
    PATH_MODE_SAMPLES,
    Branch,
    DamperReading,
)
from agrosim.errors import SimulationError
from agrosim.model import ArmParameters
from agrosim.physics.dynamics import gravity_jacobian, mass_matrix
from agrosim.physics.kinematics import format_point, forward, inverse

if TYPE_CHECKING:
    from agrosim.physics.modes import Mode

UNSTABLE_TOLERANCE = 1e-9
"""Re λ / |λ| above which a mode counts as growing (well above QZ's ~1e-14 rounding)."""

Point = tuple[float, float, float]


@dataclass(frozen=True)
class PathModes:
    """The fastest linearised mode along a path, where it is, and the largest static deflection."""

    fastest: Mode
    """The mode with the largest |λ| over every sampled pose."""
    fastest_at_m: Point
    """P at the pose of :attr:`fastest` [m]."""
    unstable_at_m: Point | None
    """P at the first pose without a stable equilibrium (none, or a mode with Re λ > 0), or
    ``None`` [m]."""
    max_deflection_m: float
    """Largest distance between P undeflected (at the command) and P at rest [m], over the
    poses where the arm can rest."""
    deflection_at_m: Point
    """P (commanded) where that deflection is largest [m]."""
    reach_m: float
    """The arm's reach l2 + l3 [m], the scale of :attr:`max_deflection_m`."""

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
        mode = self.fastest
        if (
            sample_period_s is not None
            and not mode.overdamped
            and mode.f_d_hz > 0.5 / sample_period_s
        ):
            out.append(
                f"the arm's fastest mode oscillates at {mode.f_d_hz:.4g} Hz, above half the "
                f"{1 / sample_period_s:g} Hz sample rate: the maxima over the samples may miss "
                "its peaks"
            )
        if self.unstable_at_m is not None:
            out.append(
                f"the arm cannot rest at P = {format_point(np.array(self.unstable_at_m))} m: "
                "it has no stable equilibrium there (the drives are softer than gravity's pull), "
                "so the results describe the arm falling"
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
) -> PathModes:
    """Modes and static deflection of the plant ``arm`` along the line ``start_m`` → ``end_m``.

    Args:
        arm: The plant (payload merged).
        stiffness_nm_per_rad: The simulated drive's k per joint [N·m/rad].
        damping_nms_per_rad: The simulated drive's c per joint [N·m·s/rad].
        start_m: Start of the line [m].
        end_m: End of the line [m].
        branch: IK branch of the commanded poses.
        damper: Damper reading (no effect at rest, :mod:`agrosim.physics.modes`).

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
) -> PathModes:
    from agrosim.physics.modes import paper_drive_matrices, quadratic_modes  # scipy.linalg

    u = np.linspace(0.0, 1.0, PATH_MODE_SAMPLES)[:, None]
    p_cmd = np.asarray(start) + u * (np.subtract(end, start))
    q_cmd = inverse(arm, p_cmd, branch)
    fastest: tuple[float, Mode, int] | None = None
    unstable: int | None = None
    q_rest = np.full_like(q_cmd, np.nan)
    for i, q in enumerate(q_cmd):
        try:
            q_rest[i], M, C, K = paper_drive_matrices(arm, q, k, c, damper)
        except SimulationError:  # no equilibrium: the arm cannot rest here; linearise at q
            M = mass_matrix(arm, q)
            C, K = np.diag(c), np.diag(k) + gravity_jacobian(arm, q)
            unstable = i if unstable is None else unstable
        for mode in quadratic_modes(M, C, K):
            if fastest is None or mode.omega_n_rad_s > fastest[0]:
                fastest = (mode.omega_n_rad_s, mode, i)
            if unstable is None and mode.eigenvalue.real > UNSTABLE_TOLERANCE * mode.omega_n_rad_s:
                unstable = i
    assert fastest is not None  # at least one pose, three modes
    rests = np.isfinite(q_rest).all(axis=-1)
    sag = np.zeros(len(q_cmd))
    sag[rests] = np.linalg.norm(forward(arm, q_rest[rests]) - forward(arm, q_cmd[rests]), axis=-1)
    j = int(np.argmax(sag))

    def point(i: int) -> Point:
        return (float(p_cmd[i, 0]), float(p_cmd[i, 1]), float(p_cmd[i, 2]))

    return PathModes(
        fastest=fastest[1],
        fastest_at_m=point(fastest[2]),
        unstable_at_m=None if unstable is None else point(unstable),
        max_deflection_m=float(sag[j]),
        deflection_at_m=point(j),
        reach_m=arm.l2 + arm.l3,
    )

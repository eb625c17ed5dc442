"""Timing motions under joint limits: Ruckig joint moves, and straight lines of P.

A joint move is Ruckig's time-optimal jerk-limited motion in joint space, the joint limits its
limits (:func:`joint_move`). A straight line of P (an approach into the canopy) is timed along
its arc length s: with P = S + s u, the joints follow q(s) by IK (eqs 7–9) and, by the chain
rule,

    q̇ = q′ ṡ,    q̈ = q′ s̈ + q″ ṡ²,    q⃛ = q′ s⃛ + 3 q″ ṡ s̈ + q‴ ṡ³,

with the path derivatives q′ = J⁻¹u and q″ = −J⁻¹ J̇(q, q′) q′ (:func:`~agrosim.physics.
kinematics.joint_motion` at ṡ = 1, s̈ = 0) and q‴ their central difference in s
(:data:`PATH_STEP_M`). The line's own limits on ṡ, s̈, s⃛ are the joint limits divided by the
largest |q′_j| along the line, scaled together as (κ, κ², κ³) — exactly a time scaling for a
motion from rest — and :func:`time_line` finds the largest κ at which every joint's speed,
acceleration and jerk, sampled along the timed line, stay within the limits: shortening the
line by any time scaling then breaks one.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim.choices import DEFAULT_BRANCH, Branch
from agrosim.errors import ScenarioError
from agrosim.model import ArmParameters
from agrosim.physics.kinematics import format_point, inverse, joint_motion
from agrosim.scenario.path import LinePath, Reference
from agrosim.scenario.segments import JointMove
from agrosim.scenario.trajectories import CubicPieces, JointLimits, PiecesProfile, ruckig_pieces

Array = NDArray[np.float64]

PATH_STEP_M = 1e-5
"""Step of the central difference that gives q‴ from q″ along a line [m] (error O(h²) relative,
~1e-10 here)."""
TABLE_POINTS = 1025
"""Arc lengths along a line at which q′, q″, q‴ are tabulated (:attr:`LineGeometry.table`)."""
LINE_SAMPLES = 257
"""Sample times along a timed line (its knots added) at which the joint limits are checked."""
KAPPA_REL_TOL = 1e-4
"""Relative width to which :func:`time_line` bisects the largest feasible κ."""
KAPPA_SEARCH_MAX = 8.0
"""Largest κ tried [1]: the line's limits are at most this multiple of the base ones."""
KAPPA_SEARCH_STEP = 2**0.5
"""Factor between the κ tried on the way down to the first feasible one [1]."""
LIMIT_SLACK = 1e-9
"""A sampled |derivative| / limit up to 1 + this counts as within the limit (rounding)."""


def joint_move(
    arm: ArmParameters,
    start: tuple[ArrayLike, ArrayLike, ArrayLike],
    target: tuple[ArrayLike, ArrayLike, ArrayLike],
    limits: JointLimits,
    period_s: float | None = None,
) -> JointMove:
    """The time-optimal jerk-limited joint motion between two states (θ, θ̇, θ̈) [rad, /s, /s²].

    With ``period_s`` its duration is a whole number of control periods (:func:`ruckig_pieces`).
    """
    v, a, j = limits.as_arrays()
    return JointMove(ruckig_pieces(start, target, v, a, j, period_s), arm)


@dataclass(frozen=True)
class LineGeometry:
    """A straight line of P from ``start_m`` to ``end_m`` with its joint path derivatives."""

    arm: ArmParameters
    """The arm (its kinematics are used)."""
    start_m: tuple[float, float, float]
    """Start of P [m]."""
    end_m: tuple[float, float, float]
    """End of P [m]."""
    branch: Branch = DEFAULT_BRANCH
    """IK branch."""

    @property
    def length_m(self) -> float:
        """Length L [m]."""
        return float(np.linalg.norm(np.subtract(self.end_m, self.start_m)))

    @property
    def direction(self) -> Array:
        """Unit vector u from start to end."""
        return np.subtract(self.end_m, self.start_m) / self.length_m

    def derivatives(self, s: ArrayLike) -> tuple[Array, Array, Array, Array]:
        """(q, q′, q″, q‴) at arc lengths ``s`` [m]: [rad], [rad/m], [rad/m²], [rad/m³].

        Each ``s.shape + (3,)``.
        """
        s = np.asarray(s, dtype=float)
        u = self.direction
        h = PATH_STEP_M
        offsets = s[..., None] + np.array([-h, 0.0, h])  # s.shape + (3,)
        pts = np.asarray(self.start_m) + offsets[..., None] * u
        zero = np.zeros_like(pts)
        q, q1, q2 = joint_motion(self.arm, pts, np.broadcast_to(u, pts.shape), zero, self.branch)
        q3 = (q2[..., 2, :] - q2[..., 0, :]) / (2 * h)
        return q[..., 1, :], q1[..., 1, :], q2[..., 1, :], q3

    @functools.cached_property
    def table(self) -> tuple[Array, Array, Array, Array]:
        """(s, q′, q″, q‴) on :data:`TABLE_POINTS` evenly spaced arc lengths, for interpolation."""
        s = np.linspace(0.0, self.length_m, TABLE_POINTS)
        _, q1, q2, q3 = self.derivatives(s)
        return s, q1, q2, q3

    def path_derivatives(self, s: ArrayLike) -> tuple[Array, Array, Array]:
        """(q′, q″, q‴) at arc lengths ``s`` in [0, L], interpolated linearly from :attr:`table`.

        The error is O(Δs² q⁗) with Δs = L / (TABLE_POINTS − 1); for a line of 0.1 m that is
        about 1e-8 of the values (tests/test_cycles.py compares with :meth:`derivatives`).
        """
        grid, *tabs = self.table
        s = np.asarray(s, dtype=float)
        out = [np.stack([np.interp(s, grid, tab[:, j]) for j in range(3)], axis=-1) for tab in tabs]
        return out[0], out[1], out[2]

    def joint_at(self, s: ArrayLike) -> Array:
        """The joint angles at arc lengths ``s`` [rad] (IK, eqs 7–9)."""
        pts = np.asarray(self.start_m) + np.asarray(s, dtype=float)[..., None] * self.direction
        return inverse(self.arm, pts, self.branch)

    def entry_state(self, speed_mps: float) -> tuple[Array, Array, Array]:
        """(q, q̇, q̈) at the start when P enters at ``speed_mps`` with s̈ = 0."""
        q, q1, q2, _ = self.derivatives(np.zeros(1))
        return q[0], q1[0] * speed_mps, q2[0] * speed_mps**2

    def base_limits(self, limits: JointLimits) -> Array:
        """(V, A, J), the base limits of ṡ, s̈, s⃛ [m/s], [m/s²], [m/s³].

        Each is the least over joints of the joint's limit over its largest |q′_j| on the line.
        """
        worst = np.max(np.abs(self.table[1]), axis=0)
        return np.array([float(np.min(lim / worst)) for lim in limits.as_arrays()])


def line_usage(line: LineGeometry, pieces: CubicPieces, limits: JointLimits) -> Array:
    """The largest |θ̇|, |θ̈|, |θ⃛| over their limits along a timed line, (3,) [1]."""
    k = pieces.knots_s
    t = np.unique(
        np.concatenate(
            [
                np.linspace(0.0, pieces.duration_s, LINE_SAMPLES),
                np.clip(k[1:] - 1e-9, 0, None),
                np.clip(k[:-1] + 1e-9, None, pieces.duration_s),
            ]
        )
    )
    s, sd, sdd, sddd = (x[..., 0] for x in pieces.evaluate(t))
    q1, q2, q3 = line.path_derivatives(np.clip(s, 0.0, line.length_m))
    qd = q1 * sd[:, None]
    qdd = q1 * sdd[:, None] + q2 * sd[:, None] ** 2
    qddd = q1 * sddd[:, None] + 3 * q2 * (sd * sdd)[:, None] + q3 * sd[:, None] ** 3
    return limits.usage(qd, qdd, qddd)


def monotone(pieces: CubicPieces, length_m: float) -> bool:
    """The arc length never runs backwards (ṡ ≥ 0), so P never overshoots the line's end."""
    t = np.linspace(0.0, pieces.duration_s, LINE_SAMPLES)
    s, sd, _, _ = pieces.evaluate(t)
    tol = 1e-12 * max(1.0, length_m)
    return bool(np.all(sd >= -tol) and np.all(s <= length_m + tol))


def _line_pieces(
    line: LineGeometry, entry_mps: float, base: Array, kappa: float, period_s: float | None
) -> CubicPieces:
    V, A, J = base * np.array([kappa, kappa**2, kappa**3])
    start, target = (0.0, entry_mps, 0.0), (line.length_m, 0.0, 0.0)
    return ruckig_pieces(start, target, [V], [A], [J], period_s)


def time_line(
    line: LineGeometry,
    limits: JointLimits,
    entry_mps: float = 0.0,
    periods: int | None = None,
    period_s: float | None = None,
) -> tuple[Reference, float]:
    """The line timed as fast as the joint limits allow, entered at ``entry_mps``, ending at rest.

    The arc length follows Ruckig's time-optimal profile under the line's limits
    :meth:`LineGeometry.base_limits` × (κ, κ², κ³), κ bisected to the largest value whose sampled
    joint derivatives stay within ``limits`` (:func:`line_usage`); with ``period_s`` the duration
    is a whole number of control periods. ``periods`` then slows the line down to last that many
    periods by a time scaling (only from rest: ``entry_mps`` must be 0; every joint derivative of
    order k scales by (T/T')^k, so the limits still hold).

    Returns:
        (the timed line as a reference on ``line.branch``, κ).

    Raises:
        ScenarioError: no κ keeps the entry speed and the joints within the limits.
    """
    if entry_mps < 0 or not np.isfinite(entry_mps):
        raise ScenarioError(f"entry speed = {entry_mps!r} m/s must be finite and >= 0")
    if periods is not None and (entry_mps != 0.0 or period_s is None):
        raise ScenarioError("only a line from rest, on a control period, can be slowed down")
    base = line.base_limits(limits)

    def verdict(kappa: float) -> int:
        """0: feasible; −1: κ too small (P cannot stop by the line's end); +1: a limit breaks."""
        pcs = _line_pieces(line, entry_mps, base, kappa, period_s)
        if not monotone(pcs, line.length_m):
            return -1
        return 0 if bool(np.all(line_usage(line, pcs, limits) <= 1 + LIMIT_SLACK)) else 1

    # Feasible κ form an interval: too small and P cannot stop by the line's end, too large
    # and a joint limit breaks. Step from κ = 1 towards it, then bisect its upper edge.
    floor = max(entry_mps / base[0], 1e-3)
    lo, v = 1.0, verdict(1.0)
    while v != 0:
        lo = lo * KAPPA_SEARCH_STEP if v < 0 else lo / KAPPA_SEARCH_STEP
        if lo < floor or lo > KAPPA_SEARCH_MAX:
            raise ScenarioError(
                f"the line from {format_point(np.asarray(line.start_m))} to "
                f"{format_point(np.asarray(line.end_m))} m cannot be entered at "
                f"{entry_mps:.6g} m/s within the joint limits"
            )
        v_next = verdict(lo)
        if v_next == -v and v_next != 0:  # stepped over the whole interval: none is feasible
            raise ScenarioError(
                f"the line from {format_point(np.asarray(line.start_m))} to "
                f"{format_point(np.asarray(line.end_m))} m cannot be entered at "
                f"{entry_mps:.6g} m/s within the joint limits"
            )
        v = v_next
    hi = lo * KAPPA_SEARCH_STEP
    while verdict(hi) == 0:
        lo, hi = hi, hi * KAPPA_SEARCH_STEP
        if lo > KAPPA_SEARCH_MAX:
            break
    while hi - lo > KAPPA_REL_TOL * lo:
        mid = 0.5 * (lo + hi)
        if verdict(mid) == 0:
            lo = mid
        else:
            hi = mid
    pcs = _line_pieces(line, entry_mps, base, lo, period_s)
    if periods is not None and period_s is not None:
        fastest = round(pcs.duration_s / period_s)
        if periods < fastest:
            raise ScenarioError(
                f"the line cannot last {periods} periods; within the limits it needs {fastest}"
            )
        pcs = pcs.time_scaled(pcs.duration_s / (periods * period_s))
    path = LinePath(line.start_m, line.end_m, PiecesProfile(pcs))
    return Reference(path, line.branch), lo

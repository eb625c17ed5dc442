"""Checks of a scenario before it runs: a path IK can follow, joint speeds within the paper's limit.

A straight path between two reachable points may still pass over the base axis (θ1 undefined,
θ̇1 unbounded) or, for an arm with l2 ≠ l3, through the hole around the shoulder; it may touch the
workspace's boundary where the arm is stretched or folded (J singular). Each is found before any
simulation, with the time and the point where it happens.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from agrosim.choices import (
    AMAX_PER_VMAX_PER_S,
    FRONTIER_SEARCH_VMAX_MPS,
    JOINT_SPEED_LIMIT_RAD_S,
    JOINT_SPEED_THRESHOLD_TOL_MPS,
)
from agrosim.errors import WorkspaceError
from agrosim.model import ArmParameters
from agrosim.physics.kinematics import check_reachable, format_point, joint_motion

if TYPE_CHECKING:
    from agrosim.scenario.path import LinePath
    from agrosim.scenario.scenario import Scenario

SINGULAR_MARGIN_M = 1e-3
"""Closest the path may come to the base axis, or to the stretched / folded boundary [m]."""
CHECK_SAMPLES = 2001
"""Points along the path at which IK and the singularity margins are checked."""


def check_path(arm: ArmParameters, scenario: Scenario) -> None:
    """Raise :class:`WorkspaceError` if IK cannot follow the scenario's path everywhere.

    Only the path and the geometry matter, so a path that passed once is not checked again.
    """
    _check_path(arm.geometry(), scenario.path)


def check_line(arm: ArmParameters, path: LinePath) -> None:
    """Raise :class:`WorkspaceError` if IK cannot follow ``path`` (any straight line) everywhere."""
    _check_path(arm.geometry(), path)


def check_point(arm: ArmParameters, p: tuple[float, float, float]) -> None:
    """Raise :class:`WorkspaceError` unless P can be held at ``p`` with the path margins.

    Reachable, at least :data:`SINGULAR_MARGIN_M` from the base axis and from the stretched and
    folded boundaries (where J is singular).
    """
    pt = np.asarray(p, dtype=float)
    check_reachable(arm, pt)
    axis = float(np.hypot(pt[0], pt[1]))
    if axis < SINGULAR_MARGIN_M:
        raise WorkspaceError(
            f"point {format_point(pt)} m is {axis:.3g} m from the base axis, where θ1 is "
            f"undefined; keep it at least {SINGULAR_MARGIN_M:g} m away"
        )
    r = float(np.hypot(axis, pt[2] - arm.lambda1))
    inner, outer = abs(arm.l2 - arm.l3), arm.l2 + arm.l3
    if outer - r < SINGULAR_MARGIN_M or (inner > 0 and r - inner < SINGULAR_MARGIN_M):
        pose = "stretched" if outer - r < SINGULAR_MARGIN_M else "folded"
        raise WorkspaceError(
            f"point {format_point(pt)} m is {r:.6g} m from the shoulder, a singular pose (arm "
            f"{pose}); keep that distance between {inner + SINGULAR_MARGIN_M:g} and "
            f"{outer - SINGULAR_MARGIN_M:g} m"
        )


@functools.lru_cache(maxsize=1024)
def _check_path(arm: ArmParameters, path: LinePath) -> None:
    start, end = np.asarray(path.start_m), np.asarray(path.end_m)
    check_reachable(arm, np.array([start, end]))
    # Closest approach to the vertical base axis, in closed form (point–segment distance in xy).
    d = (end - start)[:2]
    u = float(np.clip(-start[:2] @ d / (d @ d), 0.0, 1.0)) if d @ d > 0 else 0.0
    closest = start + u * (end - start)
    axis_dist = float(np.hypot(closest[0], closest[1]))
    if axis_dist < SINGULAR_MARGIN_M:
        raise WorkspaceError(
            f"the path passes {axis_dist:.3g} m from the base axis at {format_point(closest)} m, "
            f"where θ1 is undefined; keep it at least {SINGULAR_MARGIN_M:g} m away"
        )
    t = np.linspace(0.0, path.duration_s, CHECK_SAMPLES)
    s, _, _ = path.profile.evaluate(t)
    p = start + (s / path.length_m)[:, None] * (end - start)
    r = np.hypot(np.hypot(p[:, 0], p[:, 1]), p[:, 2] - arm.lambda1)
    inner, outer = abs(arm.l2 - arm.l3), arm.l2 + arm.l3
    check_reachable(arm, p)
    margin = np.minimum(outer - r, r - inner if inner > 0 else np.inf)
    i = int(np.argmin(margin))
    if margin[i] < SINGULAR_MARGIN_M:
        pose = "stretched" if outer - r[i] < SINGULAR_MARGIN_M else "folded"
        raise WorkspaceError(
            f"the path reaches a singular pose (arm {pose}) at t = {t[i]:.4g} s, "
            f"P = {format_point(p[i])} m, {r[i]:.6g} m from the shoulder; keep that distance "
            f"between {inner + SINGULAR_MARGIN_M:g} and {outer - SINGULAR_MARGIN_M:g} m"
        )


@dataclass(frozen=True)
class SpeedExcess:
    """A joint whose commanded speed leaves the paper's range."""

    joint: int
    """Joint number, 1 to 3."""
    time_s: float
    """When the speed first exceeds the limit [s]."""
    speed_rad_s: float
    """The largest |θ̇| on the path [rad/s]."""

    def __str__(self) -> str:
        return (
            f"joint {self.joint} is commanded {self.speed_rad_s:.3f} rad/s (from t = "
            f"{self.time_s:.4g} s), above the paper's limit of 2π = "
            f"{JOINT_SPEED_LIMIT_RAD_S:.4f} rad/s"
        )


def joint_speed_excess(
    arm: ArmParameters, scenario: Scenario, samples: int = CHECK_SAMPLES
) -> list[SpeedExcess]:
    """Joints whose commanded speed exceeds :data:`JOINT_SPEED_LIMIT_RAD_S` along the path.

    A joint exceeds when |θ̇_j| > 2π rad/s (strictly) at any of ``samples`` evenly spaced times
    0 … T; this is the check ``agrosim simulate`` warns with (and fails with under ``--strict``).
    """
    t = np.linspace(0.0, scenario.duration_s, samples)
    p, v, a = scenario.path.evaluate(t)
    _, qd, _ = joint_motion(arm, p, v, a, scenario.branch)
    out = []
    for j in range(3):
        over = np.abs(qd[:, j]) > JOINT_SPEED_LIMIT_RAD_S
        if over.any():
            out.append(SpeedExcess(j + 1, float(t[np.argmax(over)]), float(np.abs(qd[:, j]).max())))
    return out


@dataclass(frozen=True)
class SpeedThreshold:
    """The v_max from which :func:`joint_speed_excess` flags a path, bracketed by bisection."""

    below_mps: float
    """Largest v_max found that the check accepts [m/s]."""
    above_mps: float
    """Smallest v_max found that the check flags [m/s]; above − below ≤ the bisection's tol."""
    excess: SpeedExcess
    """What the check reports at :attr:`above_mps` for the lowest-numbered joint that exceeds."""


def joint_speed_threshold(
    arm: ArmParameters,
    base: Scenario,
    amax_per_vmax_per_s: float = AMAX_PER_VMAX_PER_S,
    search_mps: tuple[float, float] = FRONTIER_SEARCH_VMAX_MPS,
    tol_mps: float = JOINT_SPEED_THRESHOLD_TOL_MPS,
    samples: int = CHECK_SAMPLES,
) -> SpeedThreshold | None:
    """Bisect v_max (a_max = ``amax_per_vmax_per_s`` · v_max, ``base``'s path) to the check's edge.

    The predicate is :func:`joint_speed_excess` itself, with its ``samples``, so the bracket is
    exactly where ``agrosim simulate --strict`` starts to refuse the path. It is monotone in
    v_max: at every point of the path the speed profile ṡ(s) grows with v_max when a_max / v_max
    is fixed, and θ̇ = J⁻¹ u ṡ (u the path's direction) grows with it.

    Returns:
        The bracket, or ``None`` if even the fastest searched v_max is accepted.

    Raises:
        ValueError: the slowest searched v_max is already flagged.
    """
    from dataclasses import replace

    def flagged(v: float) -> list[SpeedExcess]:
        s = replace(base, vmax_mps=v, amax_mps2=amax_per_vmax_per_s * v)
        return joint_speed_excess(arm, s, samples)

    lo, hi = search_mps
    if flagged(lo):
        raise ValueError(f"v_max = {lo:g} m/s already commands a joint above the limit")
    top = flagged(hi)
    if not top:
        return None
    excess = top[0]
    while hi - lo > tol_mps:
        mid = 0.5 * (lo + hi)
        found = flagged(mid)
        if found:
            hi, excess = mid, found[0]
        else:
            lo = mid
    return SpeedThreshold(lo, hi, excess)

"""The commanded path of P: a straight line with a speed profile (Table 1), and its IK reference.

The paper gives, per variant, the start and end of P, the maximum speed V_max and the maximum
acceleration a_P; the speed profiles that time the line are in :mod:`agrosim.scenario.profiles`
(re-exported here). The reference gives the joint angles by IK and, for the elastic-joint
feedforward, their exact time derivatives up to the fourth (:meth:`Reference.jet`).
"""

from __future__ import annotations

import contextlib
import threading
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim.choices import DEFAULT_BRANCH, DEFAULT_PROFILE, PROFILE, Branch, ProfileName
from agrosim.errors import ScenarioError
from agrosim.model import ArmParameters
from agrosim.physics.jets import Jet
from agrosim.physics.kinematics import joint_jet, joint_motion
from agrosim.scenario.profiles import (
    BREAKPOINT_MERGE_S,
    PROFILES,
    Profile,
    SCurveProfile,
    SinusoidalProfile,
    SmoothJerkProfile,
    SpeedProfile,
    TrapezoidalProfile,
    make_profile,
    merge_breakpoints,
)

__all__ = [
    "BREAKPOINT_MERGE_S",
    "PROFILES",
    "LinePath",
    "Profile",
    "Reference",
    "SCurveProfile",
    "SinusoidalProfile",
    "SmoothJerkProfile",
    "SpeedProfile",
    "TrapezoidalProfile",
    "merge_breakpoints",
]


@dataclass(frozen=True)
class ShapedProfile:
    """A profile convolved with an impulse train: s_sh(t) = Σ_i A_i s(t − t_i).

    The time law of an input-shaped motion (Singer & Seering, "Preshaping command inputs to
    reduce system vibration", J. Dyn. Sys. Meas. Control 112(1), 1990: the command convolved
    with the shaper's impulses; the impulses themselves are designed in
    :mod:`agrosim.control.shaping`). With A_i > 0 and Σ A_i = 1:

    * s_sh runs from 0 to the same length L and ends at T + t_N (t_N the last impulse time);
    * ṡ_sh and s̈_sh are convex combinations of the base's, so they keep its limits v_max and
      a_max and s_sh never runs backwards;
    * a straight path is affine in s, p(s) = p0 + s u, so p(s_sh(t)) = Σ A_i p(s(t − t_i)): P
      stays on the commanded line, and shaping the arc length is shaping the Cartesian command.
    """

    base: Profile
    """The unshaped time law."""
    amplitudes: tuple[float, ...]
    """Impulse amplitudes A_i [1], each > 0, summing to 1."""
    times_s: tuple[float, ...]
    """Impulse times t_i [s], ascending from t_1 = 0."""

    def __post_init__(self) -> None:
        a = np.asarray(self.amplitudes, dtype=float)
        t = np.asarray(self.times_s, dtype=float)
        if a.ndim != 1 or a.shape != t.shape or a.size == 0:
            raise ScenarioError("a shaper needs as many impulse times as amplitudes (at least one)")
        if not (np.isfinite(a).all() and np.isfinite(t).all()):
            raise ScenarioError("a shaper's amplitudes and times must be finite")
        if np.any(a <= 0) or abs(float(a.sum()) - 1.0) > 1e-9:
            raise ScenarioError(
                f"a shaper's amplitudes {a.tolist()} must each be > 0 and sum to 1 "
                f"(they sum to {float(a.sum())!r})"
            )
        if t[0] != 0.0 or np.any(np.diff(t) <= 0):
            raise ScenarioError(f"a shaper's times {t.tolist()} s must start at 0 and increase")
        object.__setattr__(self, "amplitudes", tuple(float(x) for x in a))
        object.__setattr__(self, "times_s", tuple(float(x) for x in t))

    @property
    def length_m(self) -> float:
        """Length travelled L [m] (the base's)."""
        return self.base.length_m

    @property
    def delay_s(self) -> float:
        """The time the shaper adds to the motion, t_N [s]."""
        return self.times_s[-1]

    @property
    def duration_s(self) -> float:
        """Motion time T + t_N [s]."""
        return self.base.duration_s + self.delay_s

    @property
    def continuous_derivatives(self) -> int:
        """As the base's: a sum of delayed copies is as smooth as each copy."""
        return self.base.continuous_derivatives

    def derivatives(self, t: ArrayLike, order: int) -> NDArray[np.float64]:
        """s_sh⁽ᵏ⁾(t) = Σ A_i s⁽ᵏ⁾(t − t_i) for k = 0 … ``order``, (order + 1, *t.shape)."""
        t = np.asarray(t, dtype=float)
        out = np.zeros((order + 1, *t.shape))
        for a, ti in zip(self.amplitudes, self.times_s, strict=True):
            out += a * self.base.derivatives(t - ti, order)
        return out

    @property
    def breakpoints_s(self) -> tuple[float, ...]:
        """Sorted times in (0, T + t_N] where the shaped motion is not smooth [s].

        Every phase change of every delayed copy: b + t_i for b in {0} ∪ the base's breakpoints
        and every impulse time t_i, without 0 itself, near-equal times merged.
        """
        base = (0.0, *self.base.breakpoints_s)
        times = [b + ti for b in base for ti in self.times_s]
        return merge_breakpoints([t for t in times if t > BREAKPOINT_MERGE_S])

    def evaluate(
        self, t: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(s [m], ṡ [m/s], s̈ [m/s²]) at times ``t`` [s]: Σ A_i (s, ṡ, s̈)(t − t_i)."""
        t = np.asarray(t, dtype=float)
        s, sd, sdd = np.zeros(t.shape), np.zeros(t.shape), np.zeros(t.shape)
        for a, ti in zip(self.amplitudes, self.times_s, strict=True):
            si, sdi, sddi = self.base.evaluate(t - ti)
            s += a * si
            sd += a * sdi
            sdd += a * sddi
        return s, sd, sdd


@dataclass(frozen=True)
class LinePath:
    """Straight line of P from ``start`` to ``end``, timed by a speed profile."""

    start_m: tuple[float, float, float]
    """Start of P (x, y, z) [m]."""
    end_m: tuple[float, float, float]
    """End of P (x, y, z) [m]."""
    profile: Profile
    """Arc length along the line against time; its length is the line's."""

    def __post_init__(self) -> None:
        for name in ("start_m", "end_m"):
            pt = np.asarray(getattr(self, name), dtype=float)
            if pt.shape != (3,) or not np.isfinite(pt).all():
                raise ScenarioError(
                    f"{name[:-2]} = {getattr(self, name)!r} m must be 3 finite coordinates x y z"
                )
        if self.length_m == 0:
            raise ScenarioError(
                f"start and end are the same point {self.start_m} m; the path "
                "must have a length > 0"
            )
        if abs(self.profile.length_m - self.length_m) > 1e-12 * self.length_m:
            raise ScenarioError(
                f"the speed profile covers {self.profile.length_m:.9g} m of a "
                f"{self.length_m:.9g} m line; they must be equal"
            )

    @classmethod
    def with_limits(
        cls,
        start_m: tuple[float, float, float],
        end_m: tuple[float, float, float],
        vmax_mps: float,
        amax_mps2: float,
        kind: ProfileName = DEFAULT_PROFILE,
        jmax_mps3: float | None = None,
    ) -> LinePath:
        """The line from ``start_m`` to ``end_m`` with a profile of ``kind`` and these limits.

        ``jmax_mps3`` [m/s³] is the jerk limit of the S-curves (``scurve``, ``smooth-jerk``).
        """
        PROFILE.check(kind)
        length = float(np.linalg.norm(np.subtract(end_m, start_m)))
        if not np.isfinite(length):
            raise ScenarioError(f"start {start_m} and end {end_m} m must be finite coordinates")
        if length == 0:
            raise ScenarioError(
                f"start and end are the same point {start_m} m; the path must have a length > 0"
            )
        return cls(start_m, end_m, make_profile(kind, length, vmax_mps, amax_mps2, jmax_mps3))

    @property
    def length_m(self) -> float:
        """Length of the segment [m]."""
        return float(np.linalg.norm(np.subtract(self.end_m, self.start_m)))

    @property
    def direction(self) -> NDArray[np.float64]:
        """Unit vector from start to end."""
        return np.subtract(self.end_m, self.start_m) / self.length_m

    @property
    def duration_s(self) -> float:
        """Motion time T [s]."""
        return self.profile.duration_s

    def evaluate(
        self, t: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Position, velocity and acceleration of P at times ``t`` [s].

        Returns:
            (p [m], v [m/s], a [m/s²]), each of shape ``t.shape + (3,)``.
        """
        s, sd, sdd = self.profile.evaluate(t)
        u = self.direction
        p0 = np.asarray(self.start_m, dtype=float)
        return p0 + s[..., None] * u, sd[..., None] * u, sdd[..., None] * u


@dataclass(frozen=True)
class Reference:
    """The commanded motion: P along a path, the joints following it by IK on one branch."""

    path: LinePath
    """The commanded line and its timing."""
    branch: Branch = DEFAULT_BRANCH
    """IK branch of eq. (8)."""

    @property
    def duration_s(self) -> float:
        """Motion time T [s]."""
        return self.path.duration_s

    @property
    def breakpoints_s(self) -> tuple[float, ...]:
        """Times in (0, T] where the motion is not smooth [s]."""
        return self.path.profile.breakpoints_s

    def shaped(self, amplitudes: tuple[float, ...], times_s: tuple[float, ...]) -> Reference:
        """This motion with its time law convolved with an impulse train (:class:`ShapedProfile`).

        The line and the IK branch are kept; P stays on the line.
        """
        p = self.path
        profile = ShapedProfile(p.profile, tuple(amplitudes), tuple(times_s))
        return Reference(LinePath(p.start_m, p.end_m, profile), self.branch)

    def at(
        self, arm: ArmParameters, t: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Commanded P and joint reference at times ``t`` [s] (IK of the path, eqs 7–9).

        Memoised inside :func:`memoised_ik` (each call gets arrays of its own).

        Returns:
            (p [m], q [rad], q̇ [rad/s], q̈ [rad/s²]), each ``t.shape + (3,)``.
        """
        t = np.asarray(t, dtype=float)
        key = (self, arm.geometry(), t.shape, t.tobytes()) if _IK_MEMO.depth else None
        hit = _IK_MEMO.get(key) if key else None
        if hit is not None:
            return hit[0].copy(), hit[1].copy(), hit[2].copy(), hit[3].copy()
        p, v, a = self.path.evaluate(t)
        q, qd, qdd = joint_motion(arm, p, v, a, self.branch)
        if key:
            _IK_MEMO.put(key, (p.copy(), q.copy(), qd.copy(), qdd.copy()))
        return p, q, qd, qdd

    @property
    def continuous_derivatives(self) -> int:
        """The highest derivative of the motion that is continuous (the profile's)."""
        return self.path.profile.continuous_derivatives

    def jet(self, arm: ArmParameters, t: ArrayLike, order: int) -> Jet:
        """The joint reference's jet at times ``t``: exact q, q̇, …, q⁽ᵒʳᵈᵉʳ⁾ (order ≤ 4).

        P's jet is the profile's derivatives along the line's direction; the joints follow by
        :func:`~agrosim.physics.kinematics.joint_jet`. At a breakpoint the values are those the
        profile gives there (evaluate a hair inside a piece for its one-sided limits).

        Returns:
            Jet with coefficients (order + 1, *t.shape, 3) [rad/s^k / k!].
        """
        t = np.asarray(t, dtype=float)
        d = self.path.profile.derivatives(t, order)  # (order + 1, *t.shape)
        p = d[..., None] * self.path.direction
        p[0] = p[0] + np.asarray(self.path.start_m, dtype=float)
        return joint_jet(arm, Jet.from_derivatives(p), self.branch)

    def p_cmd(self, t: ArrayLike) -> NDArray[np.float64]:
        """The commanded point P at times ``t`` [s], ``t.shape + (3,)`` [m].

        Memoised inside :func:`memoised_ik`: every case of a study on this reference samples it
        at the same times.
        """
        t = np.asarray(t, dtype=float)
        key = (self, "p_cmd", t.shape, t.tobytes()) if _IK_MEMO.depth else None
        hit = _IK_MEMO.get(key) if key else None
        if hit is not None:
            return hit[0].copy()
        p = self.path.evaluate(t)[0]
        if key:
            _IK_MEMO.put(key, (p.copy(),))
        return p


IK_MEMO_BYTES = 64 * 1024**2
"""Most memory :meth:`Reference.at`'s memo keeps [bytes] (results and keys)."""


class _Memo:
    """Results of :meth:`Reference.at` and :meth:`Reference.p_cmd` by their keys, newest last.

    The keys: (reference, geometry, times) and (reference, "p_cmd", times). Every compensation,
    drive value and controller-model error of a study evaluates the same reference at the same
    times (a step table's nodes and midpoints): the IK is done once. The key holds the times'
    bytes, so a hit is an exact match; it keeps read-only copies and hands out copies of them,
    so that no caller's array is shared. At most :data:`IK_MEMO_BYTES` are kept; the oldest
    entries go first. It is in use only in a thread inside :func:`memoised_ik` (its ``depth``
    there > 0), and emptied when the outermost such block ends: a single run keeps nothing.
    """

    def __init__(self, limit_bytes: int) -> None:
        self.limit_bytes = limit_bytes
        self._entries: OrderedDict[tuple[object, ...], tuple[NDArray[np.float64], ...]] = (
            OrderedDict()
        )
        self._sizes: dict[tuple[object, ...], int] = {}
        self._kept = 0
        self._lock = threading.Lock()
        self._local = threading.local()

    @property
    def depth(self) -> int:
        """How many :func:`memoised_ik` blocks this thread is inside."""
        return int(getattr(self._local, "depth", 0))

    @depth.setter
    def depth(self, value: int) -> None:
        self._local.depth = value

    def get(self, key: tuple[object, ...]) -> tuple[NDArray[np.float64], ...] | None:
        with self._lock:
            value = self._entries.get(key)
            if value is not None:
                self._entries.move_to_end(key)
            return value

    def put(self, key: tuple[object, ...], value: tuple[NDArray[np.float64], ...]) -> None:
        size = sum(a.nbytes for a in value) + len(key[-1])  # type: ignore[arg-type]
        if size > self.limit_bytes:
            return
        for a in value:
            a.flags.writeable = False
        with self._lock:
            if key in self._entries:
                return
            self._entries[key] = value
            self._sizes[key] = size
            self._kept += size
            while self._kept > self.limit_bytes:
                old, _ = self._entries.popitem(last=False)
                self._kept -= self._sizes.pop(old)

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()
            self._sizes.clear()
            self._kept = 0


_IK_MEMO = _Memo(IK_MEMO_BYTES)


@contextlib.contextmanager
def memoised_ik() -> Iterator[None]:
    """Memoise :meth:`Reference.at` and :meth:`Reference.p_cmd` inside the block, in this thread.

    For a study's many cases on few references; the memo is emptied when the outermost block
    ends.
    """
    _IK_MEMO.depth += 1  # this thread's
    try:
        yield
    finally:
        _IK_MEMO.depth -= 1
        if _IK_MEMO.depth == 0:
            _IK_MEMO.clear()


def clear_ik_memo() -> None:
    """Forget every memoised IK reference (benchmarks measure cold builds with it)."""
    _IK_MEMO.clear()

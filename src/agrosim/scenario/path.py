"""The commanded path of P: a straight line with a speed profile (Table 1), and its IK reference.

The paper gives, per variant, the start and end of P, the maximum speed V_max and the maximum
acceleration a_P. The plain reading is a constant-acceleration trapezoid: accelerate at a_max up
to v_max, cruise, brake at a_max; when the segment is too short to reach v_max the profile is a
triangle with peak speed √(L a_max). A smoother reading with the same limits, sin² acceleration
ramps, is the alternative (``profile = "sine"``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim.choices import DEFAULT_BRANCH, DEFAULT_PROFILE, PROFILE, Branch, ProfileName
from agrosim.errors import ScenarioError
from agrosim.model import ArmParameters
from agrosim.physics.kinematics import joint_motion

BREAKPOINT_MERGE_S = 1e-12
"""Breakpoints closer than this are one [s]: a triangle's ramp-up end and braking start differ
only by rounding, and an integrator must not be restarted on a segment of 1e-17 s."""


def _positive(name: str, value: float, unit: str) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ScenarioError(f"{name} = {value!r} {unit} is not allowed; it must be finite and > 0")
    return value


@dataclass(frozen=True)
class SpeedProfile:
    """Arc length s(t) along a segment of length L: ramp up, cruise at v_max, brake, symmetric.

    Subclasses give the ramp's shape. Fields are validated: all must be finite and positive.
    """

    length_m: float
    """Segment length L [m]."""
    vmax_mps: float
    """Maximum speed v_max [m/s]."""
    amax_mps2: float
    """Maximum acceleration a_max [m/s²]."""

    def __post_init__(self) -> None:
        _positive("segment length", self.length_m, "m")
        _positive("vmax", self.vmax_mps, "m/s")
        _positive("amax", self.amax_mps2, "m/s²")

    @property
    def peak_speed_mps(self) -> float:
        """Speed reached at the end of the ramp [m/s] (< v_max when the segment is too short)."""
        raise NotImplementedError

    @property
    def accel_time_s(self) -> float:
        """Duration of the ramp-up (and of braking) [s]."""
        raise NotImplementedError

    def ramp(self, tau: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        """(s [m], ṡ [m/s], s̈ [m/s²]) at time τ ∈ [0, accel_time_s] into the ramp-up."""
        raise NotImplementedError

    @property
    def duration_s(self) -> float:
        """Total motion time T [s]: two ramps and the cruise between them (none for a triangle)."""
        ta = self.accel_time_s
        s_ramp = float(self.ramp(np.array(ta))[0])
        return 2 * ta + max(0.0, (self.length_m - 2 * s_ramp) / self.peak_speed_mps)

    @property
    def breakpoints_s(self) -> tuple[float, ...]:
        """Sorted times in (0, T] where the motion changes phase [s].

        End of ramp-up, start of braking (the same instant for a triangle, given once) and T.
        """
        T, ta = self.duration_s, self.accel_time_s
        return merge_breakpoints((ta, T - ta, T))

    def evaluate(
        self, t: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Arc length, speed and tangential acceleration at times ``t`` [s].

        Before 0 the point rests at s = 0; after T at s = L.

        Returns:
            (s [m], ds/dt [m/s], d²s/dt² [m/s²]), each shaped like ``t``.
        """
        t = np.asarray(t, dtype=float)
        v, ta, T, L = self.peak_speed_mps, self.accel_time_s, self.duration_s, self.length_m
        tc = np.clip(t, 0.0, T)
        up, down = tc < ta, tc > T - ta
        s_up, v_up, a_up = self.ramp(np.clip(tc, 0.0, ta))
        s_dn, v_dn, a_dn = self.ramp(np.clip(T - tc, 0.0, ta))  # braking mirrors the ramp
        s_ta = self.ramp(np.array(ta))[0]
        s = np.where(up, s_up, np.where(down, L - s_dn, s_ta + v * (tc - ta)))
        sd = np.where(up, v_up, np.where(down, v_dn, v))
        sdd = np.where(up, a_up, np.where(down, -a_dn, 0.0))
        outside = (t < 0) | (t > T)
        return s, np.where(outside, 0.0, sd), np.where(outside, 0.0, sdd)


@dataclass(frozen=True)
class TrapezoidalProfile(SpeedProfile):
    """Constant acceleration a_max up to v_max: the plain reading of Table 1.

    A triangle with peak speed √(L a_max) when the segment is too short to reach v_max.
    """

    @property
    def peak_speed_mps(self) -> float:  # noqa: D102
        return min(self.vmax_mps, float(np.sqrt(self.length_m * self.amax_mps2)))

    @property
    def accel_time_s(self) -> float:  # noqa: D102
        return self.peak_speed_mps / self.amax_mps2

    def ramp(self, tau: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:  # noqa: D102
        a = self.amax_mps2
        return 0.5 * a * tau**2, a * tau, np.full_like(tau, a, dtype=float)


@dataclass(frozen=True)
class SinusoidalProfile(SpeedProfile):
    """Acceleration a_max sin²(π τ / t_r) on each ramp: continuous acceleration, same limits.

    The ramp lasts t_r = 2 v / a_max (its mean acceleration is a_max / 2); the peak speed is
    min(v_max, √(L a_max / 2)).
    """

    @property
    def peak_speed_mps(self) -> float:  # noqa: D102
        return min(self.vmax_mps, float(np.sqrt(self.length_m * self.amax_mps2 / 2)))

    @property
    def accel_time_s(self) -> float:  # noqa: D102
        return 2 * self.peak_speed_mps / self.amax_mps2

    def ramp(self, tau: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:  # noqa: D102
        a, tr = self.amax_mps2, self.accel_time_s
        w = 2 * np.pi / tr
        s = a * (tau**2 / 4 - (1 - np.cos(w * tau)) / (2 * w**2))
        v = a * (tau / 2 - np.sin(w * tau) / (2 * w))
        return s, v, a * np.sin(np.pi * tau / tr) ** 2


PROFILES: dict[str, type[SpeedProfile]] = {
    "trapezoid": TrapezoidalProfile,
    "sine": SinusoidalProfile,
}
"""Speed-profile shapes by name (the names of :data:`agrosim.choices.PROFILE`)."""


def merge_breakpoints(times: tuple[float, ...] | list[float]) -> tuple[float, ...]:
    """Sorted ``times`` with any within :data:`BREAKPOINT_MERGE_S` of the previous one dropped."""
    out: list[float] = []
    for t in sorted(float(x) for x in times):
        if not out or t - out[-1] > BREAKPOINT_MERGE_S * max(1.0, abs(t)):
            out.append(t)
    return tuple(out)


class Profile(Protocol):
    """What a path needs of a speed profile (:class:`SpeedProfile` and its relatives)."""

    @property
    def length_m(self) -> float:
        """Length travelled [m]."""
        ...

    @property
    def duration_s(self) -> float:
        """Motion time T [s]."""
        ...

    @property
    def breakpoints_s(self) -> tuple[float, ...]:
        """Sorted times in (0, T] where the motion is not smooth [s]."""
        ...

    def evaluate(
        self, t: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(s [m], ṡ [m/s], s̈ [m/s²]) at times ``t`` [s]."""
        ...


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
    ) -> LinePath:
        """The line from ``start_m`` to ``end_m`` with a profile of ``kind`` and these limits."""
        PROFILE.check(kind)
        length = float(np.linalg.norm(np.subtract(end_m, start_m)))
        if not np.isfinite(length):
            raise ScenarioError(f"start {start_m} and end {end_m} m must be finite coordinates")
        if length == 0:
            raise ScenarioError(
                f"start and end are the same point {start_m} m; the path must have a length > 0"
            )
        return cls(start_m, end_m, PROFILES[kind](length, vmax_mps, amax_mps2))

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

        Returns:
            (p [m], q [rad], q̇ [rad/s], q̈ [rad/s²]), each ``t.shape + (3,)``.
        """
        p, v, a = self.path.evaluate(t)
        q, qd, qdd = joint_motion(arm, p, v, a, self.branch)
        return p, q, qd, qdd

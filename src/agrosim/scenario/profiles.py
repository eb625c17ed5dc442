"""Speed profiles s(t) along the path: the paper's trapezoid, sin² ramps, and two S-curves.

The paper gives, per variant, the maximum speed V_max and acceleration a_P. The plain reading is
a constant-acceleration trapezoid: accelerate at a_max up to v_max, cruise, brake at a_max; when
the segment is too short to reach v_max the profile is a triangle with peak speed √(L a_max). A
smoother reading with the same limits, sin² acceleration ramps, is ``profile = "sine"``.

The trapezoid's acceleration steps put Dirac pulses into the joint jerk, so the exact
feedforward of an elastic joint — which needs q⃛ (transmission damping c_t > 0) or q⁗ (c_t = 0;
De Luca & Book 2008, §13.1.2: the link angle is a flat output and the motor torque depends on its
fourth derivative) — is unbounded. Two jerk-limited profiles remove that:

* :class:`SCurveProfile` (``scurve``): the time-optimal jerk-limited S-curve of ``ruckig``
  (L. Berscheid, T. Kröger, "Jerk-limited real-time trajectory generation with arbitrary target
  states", RSS 2021). Its seven sections have constant jerk, so s is piecewise cubic and is
  sampled exactly from the section data; s⃛ steps at the breakpoints: bounded q⃛.
* :class:`SmoothJerkProfile` (``smooth-jerk``): the same seven phases with sin² jerk pulses,
  j(τ) = j_max sin²(π τ / T_j), T_j = 2a / j_max: jerk and snap continuous, |s⃛| ≤ j_max, only s⁽⁵⁾
  steps at the breakpoints — bounded q⁗.

Every profile gives :meth:`derivatives` up to the fourth and says how many are continuous
(``continuous_derivatives``); ``breakpoints_s`` are the sorted non-smooth times after 0, ending
with T (t = 0, where every profile leaves rest, is the simulation start and is not listed).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim.errors import ScenarioError

Array = NDArray[np.float64]

BREAKPOINT_MERGE_S = 1e-12
"""Breakpoints closer than this are one [s]: a triangle's ramp-up end and braking start differ
only by rounding, and an integrator must not be restarted on a segment of 1e-17 s."""
MAX_ORDER = 4
"""Highest derivative of s(t) a profile gives."""


def _positive(name: str, value: float, unit: str) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ScenarioError(f"{name} = {value!r} {unit} is not allowed; it must be finite and > 0")
    return value


def _check_order(order: int) -> None:
    if not 0 <= order <= MAX_ORDER:
        raise ValueError(f"derivative order {order} is not in 0 … {MAX_ORDER}")


def merge_breakpoints(times: tuple[float, ...] | list[float]) -> tuple[float, ...]:
    """Sorted ``times`` with any within :data:`BREAKPOINT_MERGE_S` of the previous one dropped."""
    out: list[float] = []
    for t in sorted(float(x) for x in times):
        if not out or t - out[-1] > BREAKPOINT_MERGE_S * max(1.0, abs(t)):
            out.append(t)
    return tuple(out)


class Profile(Protocol):
    """What a path needs of a speed profile."""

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
        """Sorted times in (0, T] where the motion is not smooth, ending with T [s]."""
        ...

    @property
    def continuous_derivatives(self) -> int:
        """The highest derivative of s(t) that is continuous (1: speed, 2: acceleration, …)."""
        ...

    def evaluate(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """(s [m], ṡ [m/s], s̈ [m/s²]) at times ``t`` [s]."""
        ...

    def derivatives(self, t: ArrayLike, order: int) -> Array:
        """s⁽ᵏ⁾(t) for k = 0 … ``order`` (≤ 4), shape (order + 1, *t.shape) [m/s^k].

        Exact inside each smooth piece (at a breakpoint, one of its two one-sided values).
        """
        ...


def _mirror(
    up: Array, down: Array, cruise: Array, tc: Array, tr: float, T: float, L: float
) -> Array:
    """Assemble s⁽ᵏ⁾ from the ramp-up, the mirrored braking ramp and the cruise between them.

    Braking mirrors the ramp: s(t) = L − r(T − t), so s⁽ᵏ⁾(t) = −(−1)^k r⁽ᵏ⁾(T − t).
    """
    sign = np.array([-1.0, 1.0, -1.0, 1.0, -1.0])[: up.shape[0]]
    down = sign.reshape((-1,) + (1,) * tc.ndim) * down
    down[0] = down[0] + L
    return np.where(tc < tr, up, np.where(tc > T - tr, down, cruise))


def _at_rest(out: Array, t: Array, T: float, L: float) -> Array:
    """Before 0 the point rests at s = 0, after T at s = L."""
    out[1:] = np.where((t < 0) | (t > T), 0.0, out[1:])
    out[0] = np.where(t >= T, L, np.where(t <= 0, 0.0, out[0]))
    return out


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

    @property
    def continuous_derivatives(self) -> int:  # noqa: D102
        raise NotImplementedError

    def ramp(self, tau: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        """(s [m], ṡ [m/s], s̈ [m/s²]) at time τ ∈ [0, accel_time_s] into the ramp-up."""
        raise NotImplementedError

    def ramp_derivatives(self, tau: Array) -> Array:
        """s⁽ᵏ⁾, k = 0 … 4, at time τ ∈ [0, accel_time_s] into the ramp-up, (5, *τ.shape)."""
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

    def derivatives(self, t: ArrayLike, order: int = MAX_ORDER) -> Array:
        """s⁽ᵏ⁾(t) for k = 0 … ``order`` ≤ 4, shape (order + 1, *t.shape) [m/s^k]."""
        _check_order(order)
        t = np.asarray(t, dtype=float)
        v, ta, T, L = self.peak_speed_mps, self.accel_time_s, self.duration_s, self.length_m
        tc = np.clip(t, 0.0, T)
        up = self.ramp_derivatives(np.clip(tc, 0.0, ta))
        down = self.ramp_derivatives(np.clip(T - tc, 0.0, ta))
        cruise = np.zeros_like(up)
        cruise[0] = float(self.ramp(np.array(ta))[0]) + v * (tc - ta)
        cruise[1] = v
        # The phases are chosen as in evaluate(), so that orders 0–2 are its values exactly.
        return _at_rest(_mirror(up, down, cruise, tc, ta, T, L), t, T, L)[: order + 1]


@dataclass(frozen=True)
class TrapezoidalProfile(SpeedProfile):
    """Constant acceleration a_max up to v_max: the plain reading of Table 1.

    A triangle with peak speed √(L a_max) when the segment is too short to reach v_max. The
    acceleration steps at the breakpoints: jerk and snap are 0 inside each piece and Dirac pulses
    at its ends, which no sampled value holds.
    """

    @property
    def peak_speed_mps(self) -> float:  # noqa: D102
        return min(self.vmax_mps, float(np.sqrt(self.length_m * self.amax_mps2)))

    @property
    def accel_time_s(self) -> float:  # noqa: D102
        return self.peak_speed_mps / self.amax_mps2

    @property
    def continuous_derivatives(self) -> int:  # noqa: D102
        return 1

    def ramp(self, tau: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:  # noqa: D102
        a = self.amax_mps2
        return 0.5 * a * tau**2, a * tau, np.full_like(tau, a, dtype=float)

    def ramp_derivatives(self, tau: Array) -> Array:  # noqa: D102
        zero = np.zeros_like(tau, dtype=float)
        return np.array([*self.ramp(tau), zero, zero])


@dataclass(frozen=True)
class SinusoidalProfile(SpeedProfile):
    """Acceleration a_max sin²(π τ / t_r) on each ramp: continuous acceleration and jerk.

    The ramp lasts t_r = 2 v / a_max (its mean acceleration is a_max / 2); the peak speed is
    min(v_max, √(L a_max / 2)). Jerk a_max (π/t_r) sin(2πτ/t_r) vanishes at both ends of the ramp;
    the snap a_max 2(π/t_r)² cos(2πτ/t_r) steps there.
    """

    @property
    def peak_speed_mps(self) -> float:  # noqa: D102
        return min(self.vmax_mps, float(np.sqrt(self.length_m * self.amax_mps2 / 2)))

    @property
    def accel_time_s(self) -> float:  # noqa: D102
        return 2 * self.peak_speed_mps / self.amax_mps2

    @property
    def continuous_derivatives(self) -> int:  # noqa: D102
        return 3

    def ramp(self, tau: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:  # noqa: D102
        a, tr = self.amax_mps2, self.accel_time_s
        w = 2 * np.pi / tr
        s = a * (tau**2 / 4 - (1 - np.cos(w * tau)) / (2 * w**2))
        v = a * (tau / 2 - np.sin(w * tau) / (2 * w))
        return s, v, a * np.sin(np.pi * tau / tr) ** 2

    def ramp_derivatives(self, tau: Array) -> Array:  # noqa: D102
        a, w = self.amax_mps2, 2 * np.pi / self.accel_time_s
        jerk = 0.5 * a * w * np.sin(w * tau)
        snap = 0.5 * a * w * w * np.cos(w * tau)
        return np.array([*self.ramp(tau), jerk, snap])


def _unique(times: list[float]) -> tuple[float, ...]:
    return merge_breakpoints([t for t in times if t > BREAKPOINT_MERGE_S])


@dataclass(frozen=True)
class SCurveProfile:
    """Time-optimal jerk-limited S-curve of length L from rest to rest (``ruckig``, one DOF)."""

    length_m: float
    """Segment length L [m]."""
    vmax_mps: float
    """Maximum speed [m/s]."""
    amax_mps2: float
    """Maximum acceleration [m/s²]."""
    jmax_mps3: float
    """Maximum jerk [m/s³]."""

    def __post_init__(self) -> None:
        _positive("segment length", self.length_m, "m")
        _positive("vmax", self.vmax_mps, "m/s")
        _positive("amax", self.amax_mps2, "m/s²")
        _positive("jmax", self.jmax_mps3, "m/s³")
        self._sections  # noqa: B018 -- planning the profile validates it

    @functools.cached_property
    def _sections(self) -> tuple[Array, Array, Array, Array, Array, Array]:
        """(start times (7,), durations, jerks, and a, v, s at the section starts) from ruckig."""
        import ruckig

        inp = ruckig.InputParameter(1)
        inp.current_position, inp.target_position = [0.0], [self.length_m]
        inp.current_velocity = inp.target_velocity = [0.0]
        inp.current_acceleration = inp.target_acceleration = [0.0]
        inp.max_velocity = [self.vmax_mps]
        inp.max_acceleration = [self.amax_mps2]
        inp.max_jerk = [self.jmax_mps3]
        traj = ruckig.Trajectory(1)
        result = ruckig.Ruckig(1).calculate(inp, traj)
        if result not in (ruckig.Result.Working, ruckig.Result.Finished):
            raise ScenarioError(f"ruckig cannot plan the S-curve ({result}); check the limits")
        prof = traj.profiles[0][0]
        dur = np.array(prof.t, dtype=float)
        start = np.concatenate([[0.0], np.cumsum(dur)[:-1]])
        return (
            start,
            dur,
            np.array(prof.j, dtype=float),
            np.array(prof.a[:7], dtype=float),
            np.array(prof.v[:7], dtype=float),
            np.array(prof.p[:7], dtype=float),
        )

    @property
    def duration_s(self) -> float:
        """Motion time T [s]."""
        start, dur = self._sections[:2]
        return float(start[-1] + dur[-1])

    @property
    def breakpoints_s(self) -> tuple[float, ...]:
        """Ends of the sections of nonzero length [s] (the jerk steps there)."""
        start, dur = self._sections[:2]
        return _unique(list(start[dur > 0] + dur[dur > 0]))

    @property
    def continuous_derivatives(self) -> int:
        """2: the acceleration is continuous, the jerk steps."""
        return 2

    @property
    def peak_speed_mps(self) -> float:
        """Cruise speed [m/s]."""
        return float(self._sections[4][3])

    @property
    def accel_time_s(self) -> float:
        """Duration of the ramp-up [s]."""
        return float(self._sections[0][3])

    def derivatives(self, t: ArrayLike, order: int = MAX_ORDER) -> Array:
        """s⁽ᵏ⁾(t), k = 0 … ``order`` ≤ 4: s = s0 + v τ + a τ²/2 + j τ³/6 on each section."""
        _check_order(order)
        t = np.asarray(t, dtype=float)
        start, dur, j, a, v, p = self._sections
        T = self.duration_s
        tc = np.clip(t, 0.0, T)
        i = np.clip(np.searchsorted(start, tc, side="right") - 1, 0, 6)
        while np.any((dur[i] == 0) & (i > 0)):  # a section of zero length: the previous one
            i = np.where((dur[i] == 0) & (i > 0), i - 1, i)
        tau = tc - start[i]
        ji, ai, vi, pi = j[i], a[i], v[i], p[i]
        out = np.array(
            [
                pi + tau * (vi + tau * (ai / 2 + tau * ji / 6)),
                vi + tau * (ai + tau * ji / 2),
                ai + tau * ji,
                ji + 0 * tau,
                0 * tau,
            ]
        )
        return _at_rest(out, t, T, self.length_m)[: order + 1]

    def evaluate(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """(s [m], ṡ [m/s], s̈ [m/s²]) at times ``t`` [s]."""
        d = self.derivatives(t, 2)
        return d[0], d[1], d[2]


@dataclass(frozen=True)
class SmoothJerkProfile:
    """S-curve with sin² jerk pulses: continuous jerk and snap, |s⃛| ≤ j_max, |s̈| ≤ a_max.

    Ramp-up (0 → peak speed v): a jerk pulse j_max sin²(π τ/T_j) of length T_j = 2a/j_max raising
    the acceleration to a = min(a_max, √(v j_max / 2)), a constant-acceleration phase of length
    v/a − T_j, and the mirrored pulse bringing it back to 0; then cruise and a braking phase
    mirroring the ramp. The ramp's speed is point-symmetric about its midpoint, so it covers
    v t_r / 2 in its time t_r = 2 T_j + (v/a − T_j); when that leaves no room for a cruise the peak
    speed v < v_max solves v t_r(v) = L (brentq).
    """

    length_m: float
    """Segment length L [m]."""
    vmax_mps: float
    """Maximum speed [m/s]."""
    amax_mps2: float
    """Maximum acceleration [m/s²]."""
    jmax_mps3: float
    """Peak jerk j_max [m/s³] (a pulse's mean jerk is j_max / 2)."""

    def __post_init__(self) -> None:
        _positive("segment length", self.length_m, "m")
        _positive("vmax", self.vmax_mps, "m/s")
        _positive("amax", self.amax_mps2, "m/s²")
        _positive("jmax", self.jmax_mps3, "m/s³")

    def _ramp_times(self, v: float) -> tuple[float, float, float]:
        """(a, T_j, T_a) of a ramp to speed v."""
        a = min(self.amax_mps2, math.sqrt(v * self.jmax_mps3 / 2))
        tj = 2 * a / self.jmax_mps3
        return a, tj, max(v / a - tj, 0.0)

    @functools.cached_property
    def _plan(self) -> tuple[float, float, float, float, float]:
        """(peak speed v, a, T_j, T_a, ramp time t_r)."""
        from scipy.optimize import brentq

        def ramp_length(v: float) -> float:
            _, tj, ta = self._ramp_times(v)
            return v * (2 * tj + ta) / 2

        v = self.vmax_mps
        if 2 * ramp_length(v) > self.length_m:
            v = brentq(lambda x: 2 * ramp_length(x) - self.length_m, 1e-12 * v, v, xtol=1e-15)
        a, tj, ta = self._ramp_times(v)
        return v, a, tj, ta, 2 * tj + ta

    @property
    def peak_speed_mps(self) -> float:
        """Cruise speed [m/s]."""
        return self._plan[0]

    @property
    def accel_time_s(self) -> float:
        """Duration of the ramp-up [s]."""
        return self._plan[4]

    @property
    def continuous_derivatives(self) -> int:
        """4: the snap is continuous, its derivative steps."""
        return 4

    @property
    def duration_s(self) -> float:
        """Motion time T [s]."""
        v, _, _, _, tr = self._plan
        return 2 * tr + (self.length_m - v * tr) / v

    @property
    def breakpoints_s(self) -> tuple[float, ...]:
        """Ends of the jerk pulses and phases [s]."""
        _, _, tj, ta, tr = self._plan
        T = self.duration_s
        return _unique([tj, tj + ta, tr, T - tr, T - tr + tj, T - tj, T])

    def _ramp(self, tau: Array) -> Array:
        """s⁽ᵏ⁾, k = 0 … 4, of the ramp-up at τ ∈ [0, t_r], (5, *τ.shape)."""
        v, a, tj, ta, tr = self._plan
        J, w = self.jmax_mps3, 2 * math.pi / tj

        def pulse(x: Array) -> list[Array]:  # the first jerk pulse, x ∈ [0, T_j]
            sx, cx = np.sin(w * x), np.cos(w * x)
            return [
                J / 2 * (x**3 / 6 - x / w**2 + sx / w**3),
                J / 2 * (x**2 / 2 - (1 - cx) / w**2),
                J / 2 * (x - sx / w),
                J / 2 * (1 - cx),
                J / 2 * w * sx,
            ]

        s1, v1 = pulse(np.array(tj))[:2]
        x1, x2 = np.clip(tau, 0, tj), np.clip(tau - tj, 0, ta)
        x3 = np.clip(tr - tau, 0, tj)  # time left in the ramp
        A, C = pulse(x1), pulse(x3)
        B = [s1 + v1 * x2 + a * x2**2 / 2, v1 + a * x2, np.full_like(x2, a), 0 * x2, 0 * x2]
        Cm = [v * tr / 2 - v * x3 + C[0], v - C[1], C[2], -C[3], C[4]]
        in_a, in_b = tau < tj, tau < tj + ta
        return np.array([np.where(in_a, A[k], np.where(in_b, B[k], Cm[k])) for k in range(5)])

    def derivatives(self, t: ArrayLike, order: int = MAX_ORDER) -> Array:
        """s⁽ᵏ⁾(t), k = 0 … ``order`` ≤ 4, in closed form (class doc)."""
        _check_order(order)
        t = np.asarray(t, dtype=float)
        v, _, _, _, tr = self._plan
        T, L = self.duration_s, self.length_m
        tc = np.clip(t, 0.0, T)
        up = self._ramp(np.clip(tc, 0, tr))
        down = self._ramp(np.clip(T - tc, 0, tr))
        cruise = np.zeros_like(up)
        cruise[0] = v * tr / 2 + v * (tc - tr)
        cruise[1] = v
        return _at_rest(_mirror(up, down, cruise, tc, tr, T, L), t, T, L)[: order + 1]

    def evaluate(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """(s [m], ṡ [m/s], s̈ [m/s²]) at times ``t`` [s]."""
        d = self.derivatives(t, 2)
        return d[0], d[1], d[2]


PROFILES: dict[str, type] = {
    "trapezoid": TrapezoidalProfile,
    "sine": SinusoidalProfile,
    "scurve": SCurveProfile,
    "smooth-jerk": SmoothJerkProfile,
}
"""Speed-profile classes by name (the names of :data:`agrosim.choices.PROFILE`)."""
JERK_LIMITED = frozenset(("scurve", "smooth-jerk"))
"""The profiles that take a jerk limit."""


@functools.lru_cache(maxsize=4096)
def make_profile(
    kind: str, length_m: float, vmax_mps: float, amax_mps2: float, jmax_mps3: float | None
) -> Profile:
    """The profile ``kind`` of a segment with these limits (built once per set of values).

    Raises:
        ScenarioError: a value is out of range, or a jerk limit is missing or not wanted.
    """
    cls = PROFILES[kind]
    if kind in JERK_LIMITED:
        if jmax_mps3 is None:
            raise ScenarioError(f"the {kind} profile needs a jerk limit jmax [m/s³]")
        return cls(length_m, vmax_mps, amax_mps2, jmax_mps3)  # type: ignore[no-any-return,unused-ignore]
    return cls(length_m, vmax_mps, amax_mps2)  # type: ignore[no-any-return,unused-ignore]

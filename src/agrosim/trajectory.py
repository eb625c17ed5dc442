"""The commanded path of P: a straight line with a trapezoidal speed profile (Table 1).

The paper gives, per variant, the start and end of P, the maximum speed V_max and the maximum
acceleration a_P. The plain reading is a constant-acceleration trapezoid: accelerate at a_max up
to v_max, cruise, brake at a_max; when the segment is too short to reach v_max the profile is a
triangle with peak speed √(L a_max).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim.errors import ScenarioError


def _positive(name: str, value: float, unit: str) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ScenarioError(f"{name} = {value!r} {unit} is not allowed; it must be finite and > 0")
    return value


@dataclass(frozen=True)
class TrapezoidalProfile:
    """Arc length s(t) along a segment of length L with speed limit v_max and acceleration a_max.

    Fields are validated: all must be finite and positive.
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
        """Speed reached at the end of the acceleration phase [m/s] (< v_max for a triangle)."""
        return min(self.vmax_mps, float(np.sqrt(self.length_m * self.amax_mps2)))

    @property
    def accel_time_s(self) -> float:
        """Duration of the acceleration phase (and of braking) [s]."""
        return self.peak_speed_mps / self.amax_mps2

    @property
    def duration_s(self) -> float:
        """Total motion time T [s]."""
        v, ta = self.peak_speed_mps, self.accel_time_s
        return 2 * ta + (self.length_m - v * ta) / v

    @property
    def breakpoints_s(self) -> tuple[float, float, float]:
        """Times where the acceleration jumps: end of ramp-up, start of braking, end [s]."""
        T, ta = self.duration_s, self.accel_time_s
        return ta, T - ta, T

    def evaluate(
        self, t: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Arc length, speed and tangential acceleration at times ``t`` [s].

        Before 0 the point rests at s = 0; after T at s = L.

        Returns:
            (s [m], ds/dt [m/s], d²s/dt² [m/s²]), each shaped like ``t``.
        """
        t = np.asarray(t, dtype=float)
        a, v, ta = self.amax_mps2, self.peak_speed_mps, self.accel_time_s
        T = self.duration_s
        tc = np.clip(t, 0.0, T)
        up = tc < ta
        down = tc > T - ta
        tb = T - tc  # time left
        s = np.where(
            up,
            0.5 * a * tc**2,
            np.where(down, self.length_m - 0.5 * a * tb**2, 0.5 * a * ta**2 + v * (tc - ta)),
        )
        sd = np.where(up, a * tc, np.where(down, a * tb, v))
        sdd = np.where(up, a, np.where(down, -a, 0.0))
        outside = (t < 0) | (t > T)
        sd = np.where(outside, 0.0, sd)
        sdd = np.where(outside, 0.0, sdd)
        return s, sd, sdd


@dataclass(frozen=True)
class LinePath:
    """Straight line of P from ``start`` to ``end`` timed by a :class:`TrapezoidalProfile`."""

    start_m: tuple[float, float, float]
    """Start of P (x, y, z) [m]."""
    end_m: tuple[float, float, float]
    """End of P (x, y, z) [m]."""
    vmax_mps: float
    """Maximum speed of P [m/s]."""
    amax_mps2: float
    """Maximum acceleration of P [m/s²]."""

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
        _positive("vmax", self.vmax_mps, "m/s")
        _positive("amax", self.amax_mps2, "m/s²")

    @property
    def length_m(self) -> float:
        """Length of the segment [m]."""
        return float(np.linalg.norm(np.subtract(self.end_m, self.start_m)))

    @property
    def direction(self) -> NDArray[np.float64]:
        """Unit vector from start to end."""
        return np.subtract(self.end_m, self.start_m) / self.length_m

    @property
    def profile(self) -> TrapezoidalProfile:
        """The speed profile along the segment."""
        return TrapezoidalProfile(self.length_m, self.vmax_mps, self.amax_mps2)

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

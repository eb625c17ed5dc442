"""Time-optimal jerk-limited motions from Ruckig, held as exact piecewise-cubic trajectories.

Ruckig (L. Berscheid, T. Kröger, "Jerk-limited real-time trajectory generation with arbitrary
target states", Robotics: Science and Systems XVII, 2021) returns, for every degree of freedom,
the time-optimal profile from any state (x, ẋ, ẍ) to any target state under velocity,
acceleration and jerk limits, all degrees of freedom synchronised to the slowest. Each profile
is a sequence of phases of constant jerk: x is a cubic polynomial in each. :func:`ruckig_pieces`
reads the phases (their durations and the state at each phase's start, ``Profile.t``, ``p``,
``v``, ``a``, ``j``, and the optional braking pre-phases ``Profile.brake`` that Ruckig prepends
when the start state exceeds a limit) into :class:`CubicPieces`, which evaluates position,
velocity, acceleration and jerk exactly and vectorised, on the union of every degree of
freedom's phase boundaries — the times where a compensation's command may not be smooth.
``tests/test_cycles.py`` checks the pieces against Ruckig's own ``Trajectory.at_time``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim import choices
from agrosim.errors import ScenarioError

Array = NDArray[np.float64]
Triple = tuple[float, float, float]
KNOT_MERGE_S = 1e-12
"""Phase boundaries of different degrees of freedom closer than this are one knot [s]."""


def _fmt(v: Any) -> str:
    return "(" + ", ".join(f"{float(x):.4g}" for x in np.ravel(v)) + ")"


def per_joint(name: str, value: float | Sequence[float], unit: str) -> Triple:
    """``value`` as three finite values > 0 (one number means the same for every joint).

    Raises:
        ScenarioError: not one number or three, or a value not finite and > 0 (one line).
    """
    items = list(value) if isinstance(value, (list, tuple, np.ndarray)) else [value] * 3
    wrong = f"{name} = {value!r} must be a number or a list of 3 numbers in {unit}"
    if len(items) != 3:
        raise ScenarioError(wrong)
    out = []
    for x in items:
        if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.number)):
            raise ScenarioError(wrong)
        x = float(x)
        if not (math.isfinite(x) and x > 0):
            raise ScenarioError(
                f"{name} = {value!r} {unit} is not allowed; every value must be finite and > 0"
            )
        out.append(x)
    return (out[0], out[1], out[2])


@dataclass(frozen=True)
class JointLimits:
    """Limits on every joint's commanded speed, acceleration and jerk (both signs alike)."""

    speed_rad_per_s: Triple
    """|θ̇_j| ≤ this [rad/s]."""
    acceleration_rad_per_s2: Triple
    """|θ̈_j| ≤ this [rad/s²]."""
    jerk_rad_per_s3: Triple
    """|θ⃛_j| ≤ this [rad/s³]."""

    def __post_init__(self) -> None:
        for name, unit in (
            ("speed_rad_per_s", "rad/s"),
            ("acceleration_rad_per_s2", "rad/s²"),
            ("jerk_rad_per_s3", "rad/s³"),
        ):
            label = "joint_" + name.split("_rad")[0]
            object.__setattr__(self, name, per_joint(label, getattr(self, name), unit))

    def as_arrays(self) -> tuple[Array, Array, Array]:
        """(speed, acceleration, jerk) limits, each (3,)."""
        return (
            np.array(self.speed_rad_per_s),
            np.array(self.acceleration_rad_per_s2),
            np.array(self.jerk_rad_per_s3),
        )

    def usage(self, qd: ArrayLike, qdd: ArrayLike, qddd: ArrayLike) -> Array:
        """The largest |derivative| / limit of each kind over samples, (3,): speed, acc., jerk [1].

        ``qd``, ``qdd``, ``qddd`` are (..., 3) samples of θ̇, θ̈, θ⃛; 1 means a limit is reached.
        """
        v, a, j = self.as_arrays()
        return np.array(
            [
                float(np.max(np.abs(np.asarray(qd)) / v, initial=0.0)),
                float(np.max(np.abs(np.asarray(qdd)) / a, initial=0.0)),
                float(np.max(np.abs(np.asarray(qddd)) / j, initial=0.0)),
            ]
        )

    def to_dict(self) -> dict[str, list[float]]:
        """The limits with their units in the keys (the task file's ``[limits]`` names)."""
        return {
            "joint_speed_rad_per_s": list(self.speed_rad_per_s),
            "joint_acceleration_rad_per_s2": list(self.acceleration_rad_per_s2),
            "joint_jerk_rad_per_s3": list(self.jerk_rad_per_s3),
        }


@dataclass(frozen=True, eq=False)
class CubicPieces:
    """x(t) in ``d`` dimensions, a cubic polynomial between consecutive knots (constant jerk).

    Between knots t_k and t_k+1, with τ = t − t_k: x = x_k + v_k τ + a_k τ²/2 + j_k τ³/6. Before
    0 it holds the start state, after the last knot it continues at constant acceleration (as
    Ruckig's trajectories do; a motion that ends at rest stays there).
    """

    knots_s: Array
    """Knot times (n + 1,), from 0, strictly increasing [s]."""
    x: Array
    """Position at each piece's start (n, d)."""
    v: Array
    """Velocity at each piece's start (n, d)."""
    a: Array
    """Acceleration at each piece's start (n, d)."""
    j: Array
    """Jerk on each piece (n, d)."""

    def __post_init__(self) -> None:
        k = np.asarray(self.knots_s, dtype=float)
        n = k.size - 1
        if n < 1 or k[0] != 0.0 or np.any(np.diff(k) <= 0):
            raise ScenarioError("a trajectory's knots must start at 0 and increase")
        for name in ("x", "v", "a", "j"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.ndim != 2 or arr.shape[0] != n or not np.isfinite(arr).all():
                raise ScenarioError(f"a trajectory's {name} must be finite, one row per piece")
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        k.flags.writeable = False
        object.__setattr__(self, "knots_s", k)

    @property
    def dimensions(self) -> int:
        """d, the number of coordinates."""
        return int(self.x.shape[1])

    @property
    def duration_s(self) -> float:
        """The last knot [s]."""
        return float(self.knots_s[-1])

    @property
    def breakpoints_s(self) -> tuple[float, ...]:
        """Every knot after 0 [s]: where the jerk jumps."""
        return tuple(float(t) for t in self.knots_s[1:])

    def evaluate(self, t: ArrayLike) -> tuple[Array, Array, Array, Array]:
        """(x, ẋ, ẍ, x⃛) at times ``t`` [s], each ``t.shape + (d,)``.

        At a knot the values are the next piece's (position, velocity and acceleration are
        continuous there; the jerk takes its right-hand value).
        """
        t = np.asarray(t, dtype=float)
        k = self.knots_s
        flat = t.reshape(-1)
        i = np.clip(np.searchsorted(k, flat, side="right") - 1, 0, k.size - 2)
        tau = np.clip(flat, 0.0, None) - k[i]
        last = flat > k[-1]
        j = np.where((last | (flat < 0))[:, None], 0.0, self.j[i])
        # After the end: the last piece's end state, continued at constant acceleration.
        x0, v0, a0 = self.x[i], self.v[i], self.a[i]
        if last.any():
            T = k[-1] - k[-2]
            xe, ve, ae = _integrate(self.x[-1], self.v[-1], self.a[-1], self.j[-1], T)
            x0 = np.where(last[:, None], xe, x0)
            v0 = np.where(last[:, None], ve, v0)
            a0 = np.where(last[:, None], ae, a0)
            tau = np.where(last, flat - k[-1], tau)
        tt = tau[:, None]
        x = x0 + v0 * tt + a0 * tt**2 / 2 + j * tt**3 / 6
        v = v0 + a0 * tt + j * tt**2 / 2
        a = a0 + j * tt
        shape = (*t.shape, self.dimensions)
        return x.reshape(shape), v.reshape(shape), a.reshape(shape), j.reshape(shape)

    def end_state(self) -> tuple[Array, Array, Array]:
        """(x, ẋ, ẍ) at the last knot, each (d,)."""
        T = float(self.knots_s[-1] - self.knots_s[-2])
        return _integrate(self.x[-1], self.v[-1], self.a[-1], self.j[-1], T)

    def time_scaled(self, factor: float) -> CubicPieces:
        """The same path run ``factor`` times faster: x'(t) = x(factor · t).

        Velocities scale by factor, accelerations by factor², jerks by factor³.
        """
        f = float(factor)
        return CubicPieces(self.knots_s / f, self.x, self.v * f, self.a * f**2, self.j * f**3)


def _integrate(x: Array, v: Array, a: Array, j: Array, tau: float) -> tuple[Array, Array, Array]:
    return (
        x + v * tau + a * tau**2 / 2 + j * tau**3 / 6,
        v + a * tau + j * tau**2 / 2,
        a + j * tau,
    )


def _phases(profile: object) -> list[tuple[float, float, float, float, float]]:
    """A Ruckig profile's phases as (duration, x, v, a, j), braking pre-phases first."""
    out = []
    brake = profile.brake  # type: ignore[attr-defined]
    if brake.duration > 0:
        for i in range(2):
            if brake.t[i] > 0:
                out.append((brake.t[i], brake.p[i], brake.v[i], brake.a[i], brake.j[i]))
    t, p, v, a, j = (profile.t, profile.p, profile.v, profile.a, profile.j)  # type: ignore[attr-defined]
    for i in range(7):
        if t[i] > 0:
            out.append((t[i], p[i], v[i], a[i], j[i]))
    return out


def ruckig_pieces(
    start: tuple[ArrayLike, ArrayLike, ArrayLike],
    target: tuple[ArrayLike, ArrayLike, ArrayLike],
    max_velocity: ArrayLike,
    max_acceleration: ArrayLike,
    max_jerk: ArrayLike,
    period_s: float | None = None,
) -> CubicPieces:
    """The time-optimal jerk-limited motion from ``start`` to ``target``, every axis synchronised.

    With ``period_s`` its duration is the shortest whole multiple of that control period
    (Ruckig's ``DurationDiscretization.Discrete``), so that motions put end to end keep every
    junction on the controller's (and the engines' sample) grid.

    Args:
        start: (x, ẋ, ẍ) at t = 0, each (d,).
        target: (x, ẋ, ẍ) to reach, each (d,).
        max_velocity: |ẋ| limit per axis (d,).
        max_acceleration: |ẍ| limit per axis (d,).
        max_jerk: |x⃛| limit per axis (d,).
        period_s: Control period the duration is a multiple of [s] (``None``: any duration).

    Raises:
        ScenarioError: Ruckig finds no motion (a target state outside the limits).
    """
    from ruckig import (
        DurationDiscretization,
        InputParameter,
        Result,
        Ruckig,
        RuckigError,
        Trajectory,
    )

    x0, v0, a0 = (np.atleast_1d(np.asarray(s, dtype=float)) for s in start)
    x1, v1, a1 = (np.atleast_1d(np.asarray(s, dtype=float)) for s in target)
    d = x0.size
    inp = InputParameter(d)
    inp.current_position, inp.current_velocity, inp.current_acceleration = (
        x0.tolist(),
        v0.tolist(),
        a0.tolist(),
    )
    inp.target_position, inp.target_velocity, inp.target_acceleration = (
        x1.tolist(),
        v1.tolist(),
        a1.tolist(),
    )
    inp.max_velocity = np.broadcast_to(np.asarray(max_velocity, float), (d,)).tolist()
    inp.max_acceleration = np.broadcast_to(np.asarray(max_acceleration, float), (d,)).tolist()
    inp.max_jerk = np.broadcast_to(np.asarray(max_jerk, float), (d,)).tolist()
    traj = Trajectory(d)
    if period_s is not None:
        inp.duration_discretization = DurationDiscretization.Discrete
        otg = Ruckig(d, float(period_s))
    else:
        otg = Ruckig(d)
    try:
        result = otg.calculate(inp, traj)
    except (RuckigError, ValueError) as exc:  # a result code the binding lacks: ValueError
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if "-101" in why:
            why = "the motion would take longer than Ruckig can time (ErrorTrajectoryDuration)"
        elif len(why) > 120:
            why = why[:117] + "…"
        raise ScenarioError(
            f"no jerk-limited motion from {_fmt(x0)} to {_fmt(x1)} within the limits (speed "
            f"{_fmt(inp.max_velocity)}, acceleration {_fmt(inp.max_acceleration)}, jerk "
            f"{_fmt(inp.max_jerk)}): {why}; use limits this arm can reach, within about "
            f"{choices.RUCKIG_LIMIT_RANGE[0]:g} … {choices.RUCKIG_LIMIT_RANGE[1]:g} in their units"
        ) from None
    if result not in (Result.Working, Result.Finished):
        raise ScenarioError(
            f"no jerk-limited motion from {x0.tolist()} to {x1.tolist()} (target velocity "
            f"{v1.tolist()}, acceleration {a1.tolist()}) within the limits: Ruckig says {result}"
        )
    T = float(traj.duration)
    if not T > 0:
        raise ScenarioError(f"start and target are the same state {x0.tolist()}; nothing to move")
    per_dof = [_phases(traj.profiles[0][i]) for i in range(d)]
    ends = [np.cumsum([p[0] for p in ph]) for ph in per_dof]
    candidates = sorted({0.0, T, *(float(b) for e in ends for b in e if b < T)})
    knots = [0.0]
    for b in candidates[1:]:
        if b - knots[-1] > KNOT_MERGE_S:
            knots.append(b)
    knots[-1] = T  # the last candidate is T, or a phase end within KNOT_MERGE_S of it
    k = np.array(knots)
    n = k.size - 1
    out = np.empty((4, n, d))
    for dof, (phases, e) in enumerate(zip(per_dof, ends, strict=True)):
        for i in range(n):
            idx = int(np.searchsorted(e, 0.5 * (k[i] + k[i + 1]), side="right"))
            if idx < len(phases):
                dur, px, pv, pa, pj = phases[idx]
                begin = float(e[idx]) - dur
            else:  # after this axis's own end: its end state at constant acceleration
                if phases:
                    dur, px, pv, pa, pj = phases[-1]
                    px, pv, pa = _scalar_step(px, pv, pa, pj, dur)
                    begin = float(e[-1])
                else:
                    px, pv, pa, begin = float(x0[dof]), float(v0[dof]), float(a0[dof]), 0.0
                pj = 0.0
            out[:3, i, dof] = _scalar_step(px, pv, pa, pj, k[i] - begin)
            out[3, i, dof] = pj
    return CubicPieces(k, out[0], out[1], out[2], out[3])


def _scalar_step(x: float, v: float, a: float, j: float, tau: float) -> tuple[float, float, float]:
    return (
        x + v * tau + a * tau**2 / 2 + j * tau**3 / 6,
        v + a * tau + j * tau**2 / 2,
        a + j * tau,
    )


@dataclass(frozen=True, eq=False)
class PiecesProfile:
    """A speed profile along a line from one-dimensional :class:`CubicPieces` of arc length.

    It follows :class:`agrosim.scenario.path.Profile`, so a :class:`~agrosim.scenario.path.
    LinePath` timed by Ruckig is an ordinary line. Unlike the symmetric profiles it may start
    moving (a line entered at speed) — the arc length still runs from 0 to ``length_m``.
    """

    pieces: CubicPieces
    """s(t) [m], one dimension."""

    def __post_init__(self) -> None:
        if self.pieces.dimensions != 1:
            raise ScenarioError("a speed profile's pieces must have one dimension (the arc length)")
        if self.pieces.x[0, 0] != 0.0:
            raise ScenarioError("a speed profile must start at arc length 0")

    @property
    def length_m(self) -> float:
        """Arc length at the end [m]."""
        return float(self.pieces.end_state()[0][0])

    @property
    def duration_s(self) -> float:
        """Motion time T [s]."""
        return self.pieces.duration_s

    @property
    def breakpoints_s(self) -> tuple[float, ...]:
        """Where the jerk jumps, T included [s]."""
        return self.pieces.breakpoints_s

    def evaluate(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """(s [m], ṡ [m/s], s̈ [m/s²]) at times ``t`` [s], each shaped like ``t``."""
        s, sd, sdd, _ = self.pieces.evaluate(t)
        return s[..., 0], sd[..., 0], sdd[..., 0]

    def jerk(self, t: ArrayLike) -> Array:
        """s⃛ [m/s³] at times ``t`` [s]."""
        return self.pieces.evaluate(t)[3][..., 0]

    continuous_derivatives = 2
    """Position, speed and acceleration are continuous; the jerk steps at the knots."""

    def derivatives(self, t: ArrayLike, order: int) -> Array:
        """s⁽ᵏ⁾(t) for k = 0 … ``order`` (≤ 4), (order + 1, *t.shape) [m/s^k]: cubic pieces.

        Exact inside each piece (s⁗ = 0; at a knot the next piece's values).
        """
        return pieces_derivatives(self.pieces, t, order)[..., 0]


def pieces_derivatives(pieces: CubicPieces, t: ArrayLike, order: int) -> Array:
    """x⁽ᵏ⁾(t) of cubic pieces for k = 0 … ``order`` (≤ 4), (order + 1, *t.shape, d).

    Position to jerk from :meth:`CubicPieces.evaluate`; the fourth derivative is 0 inside every
    piece (its Dirac pulses at the knots are the breakpoints integrators stop at).
    """
    if not 0 <= order <= 4:
        raise ValueError(f"derivative order {order} is not in 0 … 4")
    x, v, a, j = pieces.evaluate(t)
    out = [x, v, a, j, np.zeros_like(x)]
    return np.stack(out[: order + 1])

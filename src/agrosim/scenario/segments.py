"""Reference motions made of segments: joint-space moves, holds, lines, one after the other.

Every engine, every compensation and every output reads a plan's reference through four members
(:class:`ReferenceMotion`): ``at(arm, t)`` → (p, q, q̇, q̈), ``p_cmd(t)``, ``breakpoints_s`` and
``duration_s``. The straight line of Table 1 (:class:`~agrosim.scenario.path.Reference`) is one
such motion; this module adds

* :class:`JointMove`: the joints follow given cubic pieces (a Ruckig motion); P is their forward
  kinematics, eqs (4)–(6);
* :class:`Hold`: the joints held at one pose (a dwell at a fruit, a wait until the arm settles);
* :class:`PiecewiseReference`: segments run back to back, each on its own clock, so that a pick
  cycle — approach, line, dwell, return, the next approach … — is one reference. Its breakpoints
  are every segment's own, shifted, and every junction: the integrators restart there and the
  compensations' splines never straddle one.

Each segment is evaluated only on its own interval; the first holds its start state before 0
and the last its end state after the end, so a cycle that starts and ends at rest does so here.
Joints are continuous in position, velocity and acceleration across junctions when the segments'
end and start states agree (:func:`junction_gaps` measures it).

For the feedforward of a two-inertia drive (:mod:`agrosim.control.motor`) a motion also gives
its joints' exact derivatives up to the fourth (:class:`JetMotion`: ``jet(arm, t, order)`` and
``continuous_derivatives``): every segment here does, as does a line
(:meth:`~agrosim.scenario.path.Reference.jet`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim.errors import ScenarioError
from agrosim.model import ArmParameters
from agrosim.physics.jets import Jet
from agrosim.physics.kinematics import forward
from agrosim.scenario.path import merge_breakpoints
from agrosim.scenario.profiles import MAX_ORDER
from agrosim.scenario.trajectories import CubicPieces, pieces_derivatives

Array = NDArray[np.float64]
Sample = tuple[Array, Array, Array, Array]


@runtime_checkable
class ReferenceMotion(Protocol):
    """What a plan, the engines and the compensations need of a reference motion."""

    @property
    def duration_s(self) -> float:
        """Motion time T [s]."""
        ...

    @property
    def breakpoints_s(self) -> tuple[float, ...]:
        """Sorted times in (0, T] where the motion is not smooth [s]."""
        ...

    def at(self, arm: ArmParameters, t: ArrayLike) -> Sample:
        """(p [m], q [rad], q̇ [rad/s], q̈ [rad/s²]) at times ``t`` [s], each ``t.shape + (3,)``."""
        ...

    def p_cmd(self, t: ArrayLike) -> Array:
        """The commanded point P at times ``t`` [s], ``t.shape + (3,)`` [m]."""
        ...

    def __hash__(self) -> int:
        """Motions key the caches of what is built along them (by identity or by value)."""
        ...


@runtime_checkable
class JetMotion(ReferenceMotion, Protocol):
    """A reference motion that also gives its joints' exact time derivatives (a jet)."""

    @property
    def continuous_derivatives(self) -> int:
        """The highest derivative of the joint motion that is continuous everywhere."""
        ...

    def jet(self, arm: ArmParameters, t: ArrayLike, order: int) -> Jet:
        """q, q̇, …, q⁽ᵒʳᵈᵉʳ⁾ (order ≤ 4) at times ``t``, coefficients (order + 1, *t.shape, 3)."""
        ...


@dataclass(frozen=True, eq=False)
class JointMove:
    """The joints follow cubic pieces q(t); P is their forward kinematics."""

    pieces: CubicPieces
    """θ(t) [rad], three dimensions."""
    geometry: ArmParameters
    """The arm's kinematics (λ1, l2, l3) that P is computed with (``ArmParameters.geometry``)."""

    def __post_init__(self) -> None:
        if self.pieces.dimensions != 3:
            raise ScenarioError("a joint move needs pieces in three dimensions (θ1, θ2, θ3)")
        object.__setattr__(self, "geometry", self.geometry.geometry())

    @property
    def duration_s(self) -> float:
        """Motion time [s]."""
        return self.pieces.duration_s

    @property
    def breakpoints_s(self) -> tuple[float, ...]:
        """Where any joint's jerk jumps, the end included [s]."""
        return self.pieces.breakpoints_s

    def at(self, arm: ArmParameters, t: ArrayLike) -> Sample:
        """P (forward kinematics of ``arm``), θ, θ̇, θ̈ at times ``t`` [s]."""
        q, qd, qdd, _ = self.pieces.evaluate(t)
        return forward(arm, q), q, qd, qdd

    def jerk(self, t: ArrayLike) -> Array:
        """θ⃛ at times ``t`` [rad/s³], ``t.shape + (3,)``."""
        return self.pieces.evaluate(t)[3]

    continuous_derivatives = 2
    """θ, θ̇ and θ̈ are continuous; θ⃛ steps at the knots (constant-jerk pieces)."""

    def jet(self, arm: ArmParameters, t: ArrayLike, order: int) -> Jet:
        """θ and its derivatives up to ``order`` (≤ 4; θ⁗ = 0 inside the pieces)."""
        return Jet.from_derivatives(pieces_derivatives(self.pieces, t, order))

    def p_cmd(self, t: ArrayLike) -> Array:
        """P at times ``t`` [m]."""
        return forward(self.geometry, self.pieces.evaluate(t)[0])


@dataclass(frozen=True, eq=False)
class Hold:
    """The joints held at rest at one pose for a while."""

    q_rad: tuple[float, float, float]
    """The held joint angles [rad]."""
    duration: float
    """How long [s] (> 0)."""
    geometry: ArmParameters
    """The arm's kinematics P is computed with."""

    def __post_init__(self) -> None:
        q = np.asarray(self.q_rad, dtype=float)
        if q.shape != (3,) or not np.isfinite(q).all():
            raise ScenarioError(f"a hold needs 3 finite joint angles, not {self.q_rad!r}")
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ScenarioError(f"a hold of {self.duration!r} s is not allowed; it must be > 0")
        object.__setattr__(self, "q_rad", (float(q[0]), float(q[1]), float(q[2])))
        object.__setattr__(self, "geometry", self.geometry.geometry())

    @property
    def duration_s(self) -> float:
        """The hold's length [s]."""
        return float(self.duration)

    @property
    def breakpoints_s(self) -> tuple[float, ...]:
        """Only its end [s]."""
        return (self.duration_s,)

    def at(self, arm: ArmParameters, t: ArrayLike) -> Sample:
        """P, θ held; θ̇ = θ̈ = 0."""
        t = np.asarray(t, dtype=float)
        q = np.broadcast_to(np.asarray(self.q_rad), (*t.shape, 3)).copy()
        zero = np.zeros_like(q)
        return forward(arm, q), q, zero, zero.copy()

    def jerk(self, t: ArrayLike) -> Array:
        """θ⃛ = 0 [rad/s³]."""
        return np.zeros((*np.shape(t), 3))

    continuous_derivatives = MAX_ORDER
    """Held: every derivative is 0."""

    def jet(self, arm: ArmParameters, t: ArrayLike, order: int) -> Jet:
        """θ held, its derivatives 0."""
        q = np.broadcast_to(np.asarray(self.q_rad), (*np.shape(t), 3))
        return Jet.constant(q, order)

    def p_cmd(self, t: ArrayLike) -> Array:
        """The held point [m]."""
        q = np.broadcast_to(np.asarray(self.q_rad), (*np.shape(t), 3))
        return forward(self.geometry, q)


@dataclass(frozen=True, eq=False)
class ShapedMove:
    """A joint move from rest to rest convolved with an impulse train: θ(t) = Σ A_i θ_b(t − t_i).

    Input shaping of a joint-space motion (Singer & Seering 1990; the impulses come from
    :mod:`agrosim.control.shaping`). With A_i > 0 and Σ A_i = 1 the shaped joint speeds,
    accelerations and jerks are convex combinations of the base move's, so they keep its limits;
    the move lasts the shaper's delay t_N longer and still ends at rest at the same pose.
    """

    base: JointMove
    """The unshaped move (at rest at both ends)."""
    amplitudes: tuple[float, ...]
    """Impulse amplitudes A_i [1], each > 0, summing to 1."""
    times_s: tuple[float, ...]
    """Impulse times t_i [s], from 0, increasing."""

    def __post_init__(self) -> None:
        a, t = np.asarray(self.amplitudes, float), np.asarray(self.times_s, float)
        if a.ndim != 1 or a.shape != t.shape or a.size == 0 or np.any(a <= 0):
            raise ScenarioError("a shaper needs as many positive amplitudes as impulse times")
        if abs(float(a.sum()) - 1) > 1e-9 or t[0] != 0 or np.any(np.diff(t) <= 0):
            raise ScenarioError("a shaper's amplitudes must sum to 1 and its times rise from 0")
        ends = self.base.at(self.base.geometry, np.array([0.0, self.base.duration_s]))
        if np.max(np.abs(ends[2])) > 1e-9 or np.max(np.abs(ends[3])) > 1e-9:
            raise ScenarioError("only a joint move from rest to rest can be input-shaped")
        object.__setattr__(self, "amplitudes", tuple(float(x) for x in a))
        object.__setattr__(self, "times_s", tuple(float(x) for x in t))

    @property
    def delay_s(self) -> float:
        """The time the shaper adds [s]."""
        return self.times_s[-1]

    @property
    def duration_s(self) -> float:
        """The base move's duration plus the delay [s]."""
        return self.base.duration_s + self.delay_s

    @property
    def breakpoints_s(self) -> tuple[float, ...]:
        """Every delayed copy's breakpoints, and each impulse time [s]."""
        base = (0.0, *self.base.breakpoints_s)
        return merge_breakpoints([b + ti for b in base for ti in self.times_s if b + ti > 0])

    def _sum(self, t: ArrayLike, f: Callable[[Array], tuple[Array, ...]]) -> list[Array]:
        t = np.asarray(t, dtype=float)
        out: list[Array] = []
        for a, ti in zip(self.amplitudes, self.times_s, strict=True):
            got = f(t - ti)  # before its start a copy rests at the start, after its end at the end
            out = (
                [a * g for g in got]
                if not out
                else [o + a * g for o, g in zip(out, got, strict=True)]
            )
        return out

    def at(self, arm: ArmParameters, t: ArrayLike) -> Sample:
        """P (forward kinematics of the shaped θ), θ, θ̇, θ̈ at times ``t`` [s]."""
        q, qd, qdd = self._sum(t, lambda tau: self.base.pieces.evaluate(tau)[:3])
        return forward(arm, q), q, qd, qdd

    def jerk(self, t: ArrayLike) -> Array:
        """θ⃛ at times ``t`` [rad/s³]."""
        return self._sum(t, lambda tau: (self.base.pieces.evaluate(tau)[3],))[0]

    continuous_derivatives = 2
    """As the base move's: a sum of delayed copies is as smooth as each."""

    def jet(self, arm: ArmParameters, t: ArrayLike, order: int) -> Jet:
        """Σ A_i of the base move's derivatives at t − t_i, up to ``order`` (≤ 4)."""
        t = np.asarray(t, dtype=float)
        d = np.zeros((order + 1, *t.shape, 3))
        for a, ti in zip(self.amplitudes, self.times_s, strict=True):
            d += a * pieces_derivatives(self.base.pieces, t - ti, order)
        return Jet.from_derivatives(d)

    def p_cmd(self, t: ArrayLike) -> Array:
        """P at times ``t`` [m]."""
        return forward(
            self.base.geometry, self._sum(t, lambda tau: (self.base.pieces.evaluate(tau)[0],))[0]
        )


@dataclass(frozen=True, eq=False)
class PiecewiseReference:
    """Segments run one after the other, each from its own t = 0."""

    segments: tuple[ReferenceMotion, ...]
    """The segments, in order."""
    labels: tuple[str, ...] = ()
    """A label per segment (what part of a cycle it is); empty: none."""
    starts_s: Array = field(init=False, repr=False)
    """Start time of each segment on the whole reference's clock (n,) [s]."""

    def __post_init__(self) -> None:
        if not self.segments:
            raise ScenarioError("a piecewise reference needs at least one segment")
        if self.labels and len(self.labels) != len(self.segments):
            raise ScenarioError("a piecewise reference needs one label per segment, or none")
        object.__setattr__(self, "segments", tuple(self.segments))
        object.__setattr__(self, "labels", tuple(self.labels))
        starts = np.concatenate([[0.0], np.cumsum([s.duration_s for s in self.segments])[:-1]])
        starts.flags.writeable = False
        object.__setattr__(self, "starts_s", starts)

    @property
    def duration_s(self) -> float:
        """The sum of the segments' durations [s]."""
        return float(self.starts_s[-1] + self.segments[-1].duration_s)

    @property
    def ends_s(self) -> Array:
        """End time of each segment (n,) [s]."""
        return self.starts_s + np.array([s.duration_s for s in self.segments])

    @property
    def breakpoints_s(self) -> tuple[float, ...]:
        """Every segment's breakpoints on the common clock (junctions included) [s]."""
        pairs = zip(self.starts_s, self.segments, strict=True)
        times = [float(t0) + b for t0, seg in pairs for b in seg.breakpoints_s]
        return merge_breakpoints(times)

    def segment_index(self, t: ArrayLike) -> NDArray[np.intp]:
        """The segment each time falls in (a junction belongs to the later segment)."""
        flat = np.asarray(t, dtype=float)
        i = np.searchsorted(self.starts_s, flat, side="right") - 1
        return np.clip(i, 0, len(self.segments) - 1)

    def label_at(self, t: ArrayLike) -> NDArray[np.str_]:
        """The label of the segment at each time, shaped like ``t``."""
        if not self.labels:
            raise ScenarioError("this piecewise reference has no labels")
        return np.asarray(self.labels)[self.segment_index(t)]

    def _each(self, t: ArrayLike, f: Callable[[Any, Array], tuple[Array, ...]]) -> list[Array]:
        """``f(segment, τ)`` on each segment's own times, gathered back into ``t``'s order."""
        t = np.asarray(t, dtype=float)
        flat = t.reshape(-1)
        idx = self.segment_index(flat)
        # Group the times by segment with one sort: O(n log n), not O(n × segments).
        order = np.argsort(idx, kind="stable")
        bounds = np.searchsorted(idx[order], np.arange(len(self.segments) + 1))
        outs: list[Array] = []
        for i in np.flatnonzero(np.diff(bounds)):
            sel = order[bounds[i] : bounds[i + 1]]
            got = f(self.segments[int(i)], flat[sel] - self.starts_s[i])
            if not outs:
                outs = [np.empty((flat.size, 3)) for _ in got]
            for o, g in zip(outs, got, strict=True):
                o[sel] = g
        return [o.reshape((*t.shape, 3)) for o in outs]

    def at(self, arm: ArmParameters, t: ArrayLike) -> Sample:
        """(p, q, q̇, q̈) at times ``t`` [s], each segment on its own interval."""
        p, q, qd, qdd = self._each(t, lambda seg, tau: seg.at(arm, tau))
        return p, q, qd, qdd

    def p_cmd(self, t: ArrayLike) -> Array:
        """The commanded point P at times ``t`` [m]."""
        return self._each(t, lambda seg, tau: (seg.p_cmd(tau),))[0]

    @property
    def continuous_derivatives(self) -> int:
        """The least of the segments' (and at most 2: the junctions join θ, θ̇, θ̈ only).

        0 if a segment gives no derivatives (it is not a :class:`JetMotion`).
        """
        own = [s.continuous_derivatives if isinstance(s, JetMotion) else 0 for s in self.segments]
        return min(2, *own)

    def jet(self, arm: ArmParameters, t: ArrayLike, order: int) -> Jet:
        """Each segment's jet on its own interval, gathered back into ``t``'s order.

        Raises:
            ScenarioError: a segment gives no derivatives (it is not a :class:`JetMotion`).
        """
        if not all(isinstance(s, JetMotion) for s in self.segments):
            raise ScenarioError("a segment of this motion gives no derivatives of its joints")
        t = np.asarray(t, dtype=float)
        flat = t.reshape(-1)
        idx = self.segment_index(flat)
        out = np.empty((order + 1, flat.size, 3))
        for i in np.unique(idx):
            sel = np.flatnonzero(idx == i)
            seg = self.segments[int(i)]
            out[:, sel] = seg.jet(arm, flat[sel] - self.starts_s[i], order).c  # type: ignore[attr-defined]
        return Jet(out.reshape((order + 1, *t.shape, 3)))


def junction_gaps(reference: PiecewiseReference, arm: ArmParameters) -> Array:
    """|jump| of (p, q, q̇, q̈) at every junction, (n − 1, 4) [m], [rad], [rad/s], [rad/s²].

    Each segment's end state against the next one's start state; a reference whose segments
    were planned to meet has gaps at rounding level.
    """
    out = []
    for a, b in zip(reference.segments[:-1], reference.segments[1:], strict=True):
        end = a.at(arm, np.array([a.duration_s]))
        start = b.at(arm, np.zeros(1))
        out.append([float(np.max(np.abs(x[0] - y[0]))) for x, y in zip(end, start, strict=True)])
    return np.array(out).reshape(-1, 4)


def concatenate(parts: Sequence[PiecewiseReference]) -> PiecewiseReference:
    """One piecewise reference of several, back to back (their labels kept)."""
    segments = tuple(s for p in parts for s in p.segments)
    labels = tuple(lab for p in parts for lab in p.labels)
    return PiecewiseReference(segments, labels if len(labels) == len(segments) else ())

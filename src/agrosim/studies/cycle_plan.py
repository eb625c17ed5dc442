"""A pick cycle's plan: the task resolved on the arm, each fruit's segments and roles, windows.

:class:`CycleContext` is a task resolved on an arm (joint targets, approach lines, limits, the
drive); :class:`CyclePlan` holds every fruit's :class:`FruitPart`. The windows are where the
tolerance applies; the timings say what each fruit's time is spent on; and the error in those
windows is measured here.

A cycle is one :class:`~agrosim.scenario.segments.PiecewiseReference` made of every fruit's
:class:`FruitPart` in visiting order. Each segment has a role (:data:`ROLE_PHASE`): ``move``
(a joint move towards the fruit), ``wait`` (held at the approach line's start until the arm has
settled), ``line`` (the approach line), ``settle`` (held at the fruit until the arm has settled),
``dwell`` and ``return`` (back to the home point). The tolerance applies on every ``line`` and
``dwell`` segment (:class:`Window`); measuring is done on the engines' common 1 ms samples
(:func:`window_maxima`, :func:`settle_time`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agrosim import choices
from agrosim.choices import CYCLE_PHASES, SAMPLE_PERIOD_S, CompensationName
from agrosim.engines.base import SimulationResult
from agrosim.errors import ScenarioError, SimulationError
from agrosim.model import ArmParameters, load_parameters
from agrosim.physics.kinematics import inverse
from agrosim.plan import Plan, build_plan
from agrosim.scenario import Scenario
from agrosim.scenario.segments import Hold, JointMove, PiecewiseReference, ReferenceMotion
from agrosim.scenario.task import PickTask
from agrosim.scenario.timing import LineGeometry, joint_move
from agrosim.scenario.trajectories import JointLimits

Array = NDArray[np.float64]

MOVE, DWELL, RETURN = CYCLE_PHASES
ROLE_PHASE = {
    "move": MOVE,
    "wait": MOVE,
    "line": MOVE,
    "settle": MOVE,
    "dwell": DWELL,
    "return": RETURN,
}
"""Each segment role and the phase (``timeseries.csv``'s ``phase`` column) it belongs to."""
WINDOW_ROLES = {"line": "approach", "dwell": "dwell"}
"""Roles on which the tolerance applies, and the window kind each makes."""
SAMPLE_SLACK_S = 1e-9
"""Samples this close outside a window still count as inside it [s] (rounding of sums)."""
PERIOD_S = SAMPLE_PERIOD_S
"""The control period every segment's duration is a multiple of [s] (the engines' sample period),
so that a fruit's windows sit on the same sample grid in the whole cycle as in the per-fruit
simulations that measured them."""
ZERO = np.zeros(3)
ZERO.flags.writeable = False


def rest_state(q: Array) -> tuple[Array, Array, Array]:
    """(θ, θ̇, θ̈) at rest at ``q``."""
    return (np.asarray(q, dtype=float), ZERO, ZERO)


@dataclass(frozen=True, eq=False)
class CycleContext:
    """A task resolved on an arm: joint targets, approach lines, limits, the drive scenario."""

    task: PickTask
    """The task."""
    arm: ArmParameters
    """The nominal arm (what the planners know)."""
    limits: JointLimits
    """The joint limits both planners obey."""
    drive: Scenario
    """The drive (values, damper reading, payload, initial state) the cycle runs on."""
    model: str | Path | None
    """The model file."""
    q_home: Array
    """IK of the home point [rad]."""
    q_fruits: Array
    """IK of each fruit (n, 3) [rad]."""
    lines: tuple[LineGeometry | None, ...]
    """Each fruit's approach line, or ``None``."""

    @property
    def n(self) -> int:
        """The number of fruits."""
        return self.task.n_fruits

    def scenario(self, compensation: CompensationName, name: str) -> Scenario:
        """The drive scenario with a compensation, unshaped, and the cycle's short tail."""
        return replace(
            self.drive,
            compensation=compensation,
            shaper=choices.DEFAULT_SHAPER,
            tail_s=choices.CYCLE_TAIL_S,
            name=name,
        )

    def hold(self, q: Array, duration_s: float) -> Hold:
        """The joints held at ``q`` for ``duration_s``."""
        return Hold((float(q[0]), float(q[1]), float(q[2])), duration_s, self.arm)

    def move(
        self, start: tuple[Array, Array, Array], target: tuple[Array, Array, Array]
    ) -> JointMove:
        """The time-optimal joint move on the control period."""
        return joint_move(self.arm, start, target, self.limits, PERIOD_S)

    def target(self, i: int) -> Array:
        """Where fruit ``i``'s joint move ends: its approach start, or the fruit."""
        line = self.lines[i]
        return line.joint_at(np.zeros(1))[0] if line is not None else self.q_fruits[i]


def cycle_context(task: PickTask, drive: Scenario, model: str | Path | None = None) -> CycleContext:
    """Check ``task`` against the arm of ``model`` and resolve it (IK on the task's branch).

    Raises:
        WorkspaceError: a point or approach line the arm cannot follow (named).
    """
    arm = load_parameters(model)
    task.check(arm)
    q_home = inverse(arm, np.asarray(task.home_m), task.branch)
    q_fruits = inverse(arm, np.asarray(task.fruits_m), task.branch)
    lines = tuple(
        LineGeometry(arm, task.standoff_m(i), task.fruits_m[i], task.branch)
        if task.approach_m
        else None
        for i in range(task.n_fruits)
    )
    return CycleContext(task, arm, task.limits_for(arm), drive, model, q_home, q_fruits, lines)


@dataclass(frozen=True, eq=False)
class FruitPart:
    """One fruit's share of a cycle: its segments in order, each with its role."""

    segments: tuple[ReferenceMotion, ...]
    """The segments, from leaving (or passing) home to being back (or passing it again)."""
    roles: tuple[str, ...]
    """The role of each segment (a key of :data:`ROLE_PHASE`)."""

    def __post_init__(self) -> None:
        if len(self.segments) != len(self.roles) or not self.segments:
            raise ScenarioError("a fruit's part needs one role per segment, and a segment")
        for r in self.roles:
            if r not in ROLE_PHASE:
                raise ScenarioError(f"segment role {r!r} is unknown; use one of {list(ROLE_PHASE)}")
        object.__setattr__(self, "segments", tuple(self.segments))
        object.__setattr__(self, "roles", tuple(self.roles))

    @property
    def duration_s(self) -> float:
        """The part's length [s]."""
        return float(sum(s.duration_s for s in self.segments))

    def time_s(self, *roles: str) -> float:
        """Time spent in segments of these roles [s]."""
        return float(
            sum(s.duration_s for s, r in zip(self.segments, self.roles, strict=True) if r in roles)
        )

    def replaced(self, role: str, segment: ReferenceMotion | None) -> FruitPart:
        """The part with its (first) segment of ``role`` replaced, inserted or removed.

        A new ``wait`` goes before the ``line``, a new ``settle`` before the ``dwell``.
        """
        segs, roles = list(self.segments), list(self.roles)
        if role in roles:
            i = roles.index(role)
            if segment is None:
                del segs[i], roles[i]
            else:
                segs[i] = segment
        elif segment is not None:
            before = {"wait": "line", "settle": "dwell"}[role]
            i = roles.index(before)
            segs.insert(i, segment)
            roles.insert(i, role)
        return FruitPart(tuple(segs), tuple(roles))

    def timing(self) -> dict[str, float]:
        """The part's time by what it is spent on [s]."""
        return {
            "move_time_s": self.time_s("move", "line"),
            "approach_time_s": self.time_s("line"),
            "settle_time_s": self.time_s("wait", "settle"),
            "wait_at_approach_s": self.time_s("wait"),
            "dwell_s": self.time_s("dwell"),
            "return_time_s": self.time_s("return"),
        }


@dataclass(frozen=True)
class Window:
    """A stretch of a cycle where ‖Δp‖ must stay within the tolerance."""

    fruit: int
    """The fruit (0-based)."""
    kind: str
    """``approach`` (the approach line) or ``dwell``."""
    start_s: float
    """Start [s] on the cycle's clock."""
    end_s: float
    """End [s]."""


@dataclass(frozen=True, eq=False)
class CyclePlan:
    """A planned pick cycle: the task, the drive scenario, and every fruit's part."""

    planner: str
    """Which planner made it (:data:`agrosim.choices.PLANNERS`)."""
    task: PickTask
    """What the cycle must do."""
    scenario: Scenario
    """The drive, its compensation and the run settings (its own line is not used)."""
    parts: tuple[FruitPart, ...]
    """One part per fruit, in visiting order."""
    planning_time_s: float = 0.0
    """Wall time the planner took [s]."""
    details: dict[str, Any] = field(default_factory=dict)
    """What the planner chose (line speeds, shapers, repairs …), JSON-ready."""

    def __post_init__(self) -> None:
        if len(self.parts) != self.task.n_fruits:
            raise ScenarioError("a cycle plan needs one part per fruit")

    @functools.cached_property
    def reference(self) -> PiecewiseReference:
        """The whole cycle as one reference, each segment labelled with its phase."""
        segs = tuple(s for p in self.parts for s in p.segments)
        labels = tuple(ROLE_PHASE[r] for p in self.parts for r in p.roles)
        return PiecewiseReference(segs, labels)

    @property
    def duration_s(self) -> float:
        """The cycle time [s]: from leaving home to being back at rest."""
        return self.reference.duration_s

    @property
    def time_per_fruit_s(self) -> float:
        """Cycle time over the number of fruits [s]."""
        return self.duration_s / self.task.n_fruits

    def part_starts_s(self) -> Array:
        """When each fruit's part starts on the cycle's clock [s]."""
        return np.concatenate([[0.0], np.cumsum([p.duration_s for p in self.parts])[:-1]])

    def windows(self) -> list[Window]:
        """Every approach line and dwell, in time order."""
        out = []
        for i, (part, t0) in enumerate(zip(self.parts, self.part_starts_s(), strict=True)):
            t = float(t0)
            for seg, role in zip(part.segments, part.roles, strict=True):
                if role in WINDOW_ROLES:
                    out.append(Window(i, WINDOW_ROLES[role], t, t + seg.duration_s))
                t += seg.duration_s
        return out

    def arrival_s(self, fruit: int) -> float:
        """When the commanded motion reaches the fruit (the start of its settle or dwell) [s]."""
        part, t = self.parts[fruit], float(self.part_starts_s()[fruit])
        for seg, role in zip(part.segments, part.roles, strict=True):
            if role in ("settle", "dwell"):
                return t
            t += seg.duration_s
        raise AssertionError("a fruit's part has a dwell")

    def with_part(self, fruit: int, part: FruitPart) -> CyclePlan:
        """The plan with one fruit's part replaced."""
        parts = list(self.parts)
        parts[fruit] = part
        return CyclePlan(
            self.planner, self.task, self.scenario, tuple(parts), self.planning_time_s, self.details
        )

    def build(self, model: str | Path | None = None) -> Plan:
        """The plan every engine integrates (the drive command built along the whole cycle)."""
        return build_plan(self.scenario, model, self.reference)


def window_maxima(result: SimulationResult, windows: list[Window]) -> Array:
    """The largest ‖Δp‖ over the samples of each window, (len(windows),) [m]."""
    e = np.linalg.norm(result.error, axis=-1)
    out = np.empty(len(windows))
    for k, w in enumerate(windows):
        sel = (result.t >= w.start_s - SAMPLE_SLACK_S) & (result.t <= w.end_s + SAMPLE_SLACK_S)
        if not sel.any():
            raise SimulationError(f"no sample falls in the {w.kind} window of fruit {w.fruit + 1}")
        out[k] = float(e[sel].max())
    return out


def settle_time(
    result: SimulationResult, start_s: float, end_s: float, tolerance_m: float
) -> float:
    """How long after ``start_s`` the arm stays within ``tolerance_m`` up to ``end_s`` [s].

    The time from ``start_s`` to the first sample after the last one (in [start, end]) where
    ‖Δp‖ > tolerance: a whole number of sample periods, 0 if there is none.

    Raises:
        SimulationError: still outside the tolerance at ``end_s`` (it does not settle in time).
    """
    e = np.linalg.norm(result.error, axis=-1)
    sel = np.flatnonzero(
        (result.t >= start_s - SAMPLE_SLACK_S) & (result.t <= end_s + SAMPLE_SLACK_S)
    )
    over = sel[e[sel] > tolerance_m]
    if over.size == 0:
        return 0.0
    if over[-1] == sel[-1]:
        raise SimulationError(
            f"the arm is still {1e3 * e[sel[-1]]:.3f} mm off at t = {result.t[sel[-1]]:.4g} s, "
            f"{end_s - start_s:g} s after arriving: it does not settle within the tolerance of "
            f"{1e3 * tolerance_m:g} mm"
        )
    period = float(result.t[1] - result.t[0])
    first_ok = int(over[-1]) + 1
    return max(0.0, math.ceil((result.t[first_ok] - start_s) / period - 1e-6) * period)

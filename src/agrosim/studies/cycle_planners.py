"""The two pick-cycle planners, under the same joint limits.

**baseline** (compliance-unaware): each segment is Ruckig's time-optimal jerk-limited motion from
rest to rest — home → approach start, the approach line, back home — and after each the arm
waits until its error is within the tolerance; the drive is commanded the IK reference with the
static-deflection compensation (without it the sag alone, up to ~4 mm, would exceed a tolerance
of 1 or 2 mm for ever). The waits are measured by simulation (:func:`measured_parts`), never
assumed; where the tolerance applies along the approach line the line is slowed down — by
whole control periods, bisected against the simulated error — until it holds there.

**agrosim** (compliance-aware): the drive is commanded with the model-based feedforward
(:mod:`agrosim.control.compensation`, the compliant joints inverted with Pinocchio's ``rnea``)
of jerk-limited motions, so the link follows the reference and no wait is needed; the approach
line is entered at speed (its entry speed optimised, bounded scalar search) and the return leg
passes through the home point without stopping (its velocity there optimised, Nelder–Mead),
since no tolerance applies there. Optionally every motion is input-shaped instead
(``shaper``: moves and lines from rest to rest, the impulses designed on the linearised modes at
each segment's end pose, :func:`agrosim.physics.modes.paper_drive_modes`). The plan is then
simulated (the batched analytic engine) and wherever a window breaks the tolerance that fruit is
re-planned with the measured waits and line of the baseline's procedure, keeping agrosim's
command — so its cycle time, too, rests on the simulated error.

Every segment's duration is a whole number of control periods (1 ms, the engines' sample
period), so that every fruit's windows sit on the same sample grid in the whole cycle as in the
per-fruit simulations that measured them.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize, minimize_scalar

from agrosim import choices
from agrosim.choices import SAMPLE_PERIOD_S, CompensationName, ShaperName
from agrosim.control.compensation import effective_drive
from agrosim.control.schedule import shape_reference
from agrosim.control.shaping import design_shaper
from agrosim.engines.base import SimulationResult
from agrosim.errors import AgrosimError, SimulationError
from agrosim.model import ArmParameters, load_parameters
from agrosim.physics.kinematics import inverse
from agrosim.physics.modes import paper_drive_modes
from agrosim.scenario import Scenario
from agrosim.scenario.path import Reference
from agrosim.scenario.segments import Hold, JointMove, PiecewiseReference, ShapedMove
from agrosim.scenario.task import PickTask
from agrosim.scenario.timing import LineGeometry, joint_move, time_line
from agrosim.scenario.trajectories import JointLimits
from agrosim.studies.cycle_plan import CyclePlan, FruitPart, settle_time, window_maxima

Array = NDArray[np.float64]
Progress = Callable[[str], None]
"""``progress(what)``: called with a short status as a planner works (a progress display)."""

AGROSIM, BASELINE = choices.PLANNERS
PERIOD_S = SAMPLE_PERIOD_S
"""The control period every segment's duration is a multiple of [s]."""
LINE_SLOWDOWN_MAX = 50
"""A baseline approach line may be slowed down to at most this many times its fastest duration."""
REPAIR_ROUNDS = 6
"""Rounds of whole-cycle simulation and repair before a plan that still breaks the tolerance is
reported as it is."""
ENTRY_SPEED_XTOL_MPS = 1e-3
"""Tolerance of the search for the approach line's entry speed [m/s]."""
HOME_VELOCITY_XTOL_RAD_S = 1e-3
"""Tolerance of the search for the joint velocity when passing home [rad/s]."""
HOME_VELOCITY_MAX_EVALS = 150
"""Evaluations allowed to that search (two Ruckig motions each)."""
INFEASIBLE_S = 1e3
"""What an infeasible candidate costs in the searches [s]."""


@dataclass(frozen=True)
class AgrosimOptions:
    """How agrosim's planner commands and times the cycle."""

    compensation: CompensationName = "feedforward"
    """The drive command (:data:`agrosim.choices.COMPENSATION`)."""
    shaper: ShaperName = "none"
    """Input-shape every move and line from rest to rest with this shaper (``none``: no)."""
    line_entry: bool = True
    """Enter the approach line at speed (else from rest)."""
    blend_home: bool = True
    """Pass through home without stopping (else stop there)."""

    def __post_init__(self) -> None:
        choices.COMPENSATION.check(self.compensation)
        choices.SHAPER.check(self.shaper)

    def to_dict(self) -> dict[str, Any]:
        """The options, JSON-ready."""
        return {
            "compensation": self.compensation,
            "shaper": self.shaper,
            "line_entry": self.line_entry,
            "blend_home": self.blend_home,
        }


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


ZERO = np.zeros(3)


def _rest(q: Array) -> tuple[Array, Array, Array]:
    return (np.asarray(q, dtype=float), ZERO, ZERO)


# --- agrosim ---------------------------------------------------------------------------------


def _approach(
    ctx: CycleContext, i: int, start: tuple[Array, Array, Array], entry_mps: float
) -> tuple[JointMove, Reference | None]:
    """Fruit ``i``'s joint move from ``start`` and its line entered at ``entry_mps``."""
    line = ctx.lines[i]
    if line is None:
        return ctx.move(start, _rest(ctx.q_fruits[i])), None
    ref, _ = time_line(line, ctx.limits, entry_mps, period_s=PERIOD_S)
    return ctx.move(start, line.entry_state(entry_mps)), ref


def _entry_speed(ctx: CycleContext, i: int) -> float:
    """The entry speed of fruit ``i``'s line that makes move (from rest at home) + line shortest."""
    line = ctx.lines[i]
    assert line is not None
    start = _rest(ctx.q_home)

    def cost(v: float, period: float | None = None) -> float:
        try:
            ref, _ = time_line(line, ctx.limits, v, period_s=period)
            move = joint_move(ctx.arm, start, line.entry_state(v), ctx.limits, period)
        except AgrosimError:
            return INFEASIBLE_S
        return move.duration_s + ref.duration_s

    # The fastest entry from which the line can still stop within the limits, bisected: above
    # it every candidate is infeasible, which a bounded search cannot work with.
    lo, top = 0.0, float(line.base_limits(ctx.limits)[0])
    while top - lo > ENTRY_SPEED_XTOL_MPS:
        mid = 0.5 * (lo + top)
        try:
            time_line(line, ctx.limits, mid)
            lo = mid
        except AgrosimError:
            top = mid
    top = lo
    best = minimize_scalar(
        cost, bounds=(0.0, top), method="bounded", options={"xatol": ENTRY_SPEED_XTOL_MPS}
    )
    v = float(best.x)
    return v if cost(v, PERIOD_S) < cost(0.0, PERIOD_S) else 0.0  # as the plan will time it


def _home_velocity(ctx: CycleContext, q_from: Array, target: tuple[Array, Array, Array]) -> Array:
    """θ̇ at home making (fruit at rest → home) + (home → ``target``) shortest [rad/s]."""
    home = ctx.q_home

    def cost(v: Array, period: float | None = None) -> float:
        try:
            back = joint_move(ctx.arm, _rest(q_from), (home, v, ZERO), ctx.limits, period)
            out = joint_move(ctx.arm, (home, v, ZERO), target, ctx.limits, period)
        except AgrosimError:
            return INFEASIBLE_S
        return back.duration_s + out.duration_s

    simplex = np.vstack([ZERO, 0.5 * np.eye(3)])
    res = minimize(
        cost,
        ZERO,
        method="Nelder-Mead",
        options={
            "xatol": HOME_VELOCITY_XTOL_RAD_S,
            "fatol": 1e-6,
            "maxfev": HOME_VELOCITY_MAX_EVALS,
            "initial_simplex": simplex,
        },
    )
    v = np.asarray(res.x, dtype=float)
    # Searched on continuous durations (smooth); kept only if it wins on the control period.
    return v if cost(v, PERIOD_S) < cost(ZERO, PERIOD_S) else ZERO.copy()


def _shaped_parts(ctx: CycleContext, kind: ShaperName) -> tuple[list[FruitPart], list[Any]]:
    """Every motion from rest to rest, each input-shaped on its end pose's modes."""
    k, c = effective_drive(ctx.scenario(choices.DEFAULT_COMPENSATION, ""), ctx.arm)
    parts, shapers = [], []

    def shaped(move: JointMove) -> ShapedMove:
        q_end = move.pieces.end_state()[0]
        sh = design_shaper(kind, paper_drive_modes(ctx.arm, q_end, k, c))
        shapers.append({"name": sh.name, "delay_s": sh.delay_s})
        return ShapedMove(move, sh.amplitudes, sh.times_s)

    for i in range(ctx.n):
        segs: list[Any] = [shaped(ctx.move(_rest(ctx.q_home), _rest(ctx.target(i))))]
        roles = ["move"]
        line = ctx.lines[i]
        if line is not None:
            ref, _ = time_line(line, ctx.limits, 0.0, period_s=PERIOD_S)
            ref_sh, sh = shape_reference(ref, ctx.arm, k, c, kind)
            shapers.append({"name": sh.name, "delay_s": sh.delay_s})
            segs.append(ref_sh)
            roles.append("line")
        segs += [
            ctx.hold(ctx.q_fruits[i], ctx.task.dwell_s),
            shaped(ctx.move(_rest(ctx.q_fruits[i]), _rest(ctx.q_home))),
        ]
        roles += ["dwell", "return"]
        parts.append(FruitPart(tuple(segs), tuple(roles)))
    return parts, shapers


def plan_agrosim(
    ctx: CycleContext,
    options: AgrosimOptions | None = None,
    engine: Any = None,
    progress: Progress | None = None,
) -> CyclePlan:
    """The compliance-aware cycle of agrosim, its tolerance checked (and repaired) by simulation."""
    t0 = time.perf_counter()
    options = options if options is not None else AgrosimOptions()
    scenario = ctx.scenario(options.compensation, f"cycle ({AGROSIM})")
    details: dict[str, Any] = {"options": options.to_dict()}
    if options.shaper != choices.SHAPER.default:
        parts, shapers = _shaped_parts(ctx, options.shaper)
        details["shapers"] = shapers
    else:
        entry = []
        for i in range(ctx.n):
            if progress:
                progress(f"approach line entry speeds, fruit {i + 1}/{ctx.n}")
            line_entry = ctx.lines[i] is not None and options.line_entry
            entry.append(_entry_speed(ctx, i) if line_entry else 0.0)
        targets = []
        for i in range(ctx.n):
            line = ctx.lines[i]
            targets.append(
                line.entry_state(entry[i]) if line is not None else _rest(ctx.q_fruits[i])
            )
        v_home = []
        for i in range(ctx.n):
            if progress:
                progress(f"passing home, fruit {i + 1}/{ctx.n}")
            blend = options.blend_home and i + 1 < ctx.n
            v_home.append(
                _home_velocity(ctx, ctx.q_fruits[i], targets[i + 1]) if blend else ZERO.copy()
            )
        parts = []
        for i in range(ctx.n):
            start = (ctx.q_home, v_home[i - 1], ZERO) if i else _rest(ctx.q_home)
            move, line_ref = _approach(ctx, i, start, entry[i])
            segs: list[Any] = [move]
            roles = ["move"]
            if line_ref is not None:
                segs.append(line_ref)
                roles.append("line")
            back = ctx.move(_rest(ctx.q_fruits[i]), (ctx.q_home, v_home[i], ZERO))
            segs += [ctx.hold(ctx.q_fruits[i], ctx.task.dwell_s), back]
            roles += ["dwell", "return"]
            parts.append(FruitPart(tuple(segs), tuple(roles)))
        details["line_entry_speed_mps"] = entry
        details["home_velocity_rad_per_s"] = [v.tolist() for v in v_home]
    plan = CyclePlan(AGROSIM, ctx.task, scenario, tuple(parts), 0.0, details)
    plan = repair(ctx, plan, engine, progress)
    return replace_time(plan, time.perf_counter() - t0)


# --- the measured procedure (the baseline; agrosim's repairs) ----------------------------------


def _simulate(
    ctx: CycleContext, scenario: Scenario, refs: Sequence[PiecewiseReference], engine: Any
) -> list[SimulationResult]:
    if not refs:
        return []
    plans = [build_plan_for(ctx, scenario, r) for r in refs]
    if hasattr(engine, "simulate_each"):
        return list(engine.simulate_each(plans))
    return [engine.simulate(p) for p in plans]


def build_plan_for(ctx: CycleContext, scenario: Scenario, reference: PiecewiseReference) -> Any:
    """The engines' plan of one reference on the context's model."""
    from agrosim.plan import build_plan

    return build_plan(scenario, ctx.model, reference)


def measured_parts(
    ctx: CycleContext,
    fruits: Sequence[int],
    scenario: Scenario,
    engine: Any,
    progress: Progress | None = None,
) -> dict[int, FruitPart]:
    """Each fruit's part by the measured procedure, every fruit starting at rest at home.

    Move to the approach start (or the fruit) from rest to rest; wait there until within the
    tolerance (simulated); run the line in the fewest whole control periods whose simulated
    error stays within the tolerance (bisected, all fruits at once); wait at the fruit until
    within the tolerance; dwell; return to rest at home.
    """
    tol, horizon = ctx.task.tolerance_m, choices.SETTLE_HORIZON_S
    out: dict[int, FruitPart] = {}
    if progress:
        progress(f"waits after {len(fruits)} moves")
    moves = {i: ctx.move(_rest(ctx.q_home), _rest(ctx.target(i))) for i in fruits}
    first = _simulate(
        ctx,
        scenario,
        [PiecewiseReference((moves[i], ctx.hold(ctx.target(i), horizon))) for i in fruits],
        engine,
    )
    waits = {
        i: settle_time(r, moves[i].duration_s, moves[i].duration_s + horizon, tol)
        for i, r in zip(fruits, first, strict=True)
    }
    lines = [i for i in fruits if ctx.lines[i] is not None]
    periods: dict[int, int] = {}
    fastest: dict[int, int] = {}
    for i in lines:
        line = ctx.lines[i]
        assert line is not None
        ref, _ = time_line(line, ctx.limits, 0.0, period_s=PERIOD_S)
        fastest[i] = round(ref.duration_s / PERIOD_S)

    def with_line(i: int, n: int, after_s: float) -> PiecewiseReference:
        line = ctx.lines[i]
        assert line is not None
        segs: list[Any] = [moves[i]]
        if waits[i] > 0:
            segs.append(ctx.hold(ctx.target(i), waits[i]))
        ref, _ = time_line(line, ctx.limits, 0.0, periods=n, period_s=PERIOD_S)
        segs += [ref, ctx.hold(ctx.q_fruits[i], after_s)]
        return PiecewiseReference(tuple(segs))

    def line_error(cases: dict[int, int]) -> dict[int, float]:
        idx = list(cases)
        refs = [with_line(i, cases[i], PERIOD_S) for i in idx]
        res = _simulate(ctx, scenario, refs, engine)
        out = {}
        for i, ref, r in zip(idx, refs, res, strict=True):
            k = len(ref.segments) - 2  # the line
            w = [_window(ref, k)]
            out[i] = float(window_maxima(r, w)[0])
        return out

    # Bisection on the number of periods: lo fails (or is the fastest), hi holds.
    ok = line_error({i: fastest[i] for i in lines})
    lo = {i: fastest[i] for i in lines if ok[i] > tol}
    for i in lines:
        if ok[i] <= tol:
            periods[i] = fastest[i]
    hi = {i: fastest[i] * LINE_SLOWDOWN_MAX for i in lo}
    if hi:
        top = line_error(hi)
        stuck = [i for i in hi if top[i] > tol]
        if stuck:
            i = stuck[0]
            raise SimulationError(
                f"fruit {i + 1}'s approach line breaks the tolerance of {1e3 * tol:g} mm even "
                f"{LINE_SLOWDOWN_MAX} times slower ({1e3 * top[i]:.3f} mm)"
            )
    rounds = 0
    while lo:
        mids = {i: (lo[i] + hi[i]) // 2 for i in lo if hi[i] - lo[i] > 1}
        for i in [i for i in lo if hi[i] - lo[i] <= 1]:
            periods[i] = hi[i]
            del lo[i]
        if not mids:
            break
        err = line_error(mids)
        for i, n in mids.items():
            if err[i] <= tol:
                hi[i] = n
            else:
                lo[i] = n
        rounds += 1
        if progress:
            progress(f"approach line speeds, bisection round {rounds}")
    # The wait at the fruit, from the chosen line (or move) followed by a long hold.
    refs: dict[int, PiecewiseReference] = {}
    for i in fruits:
        if ctx.lines[i] is not None:
            refs[i] = with_line(i, periods[i], horizon)
    if refs:
        res = _simulate(ctx, scenario, list(refs.values()), engine)
        for i, r in zip(refs, res, strict=True):
            whole = refs[i]
            arrive = float(whole.ends_s[-2])
            waits_f = settle_time(r, arrive, arrive + horizon, tol)
            out[i] = _measured_part(ctx, i, moves[i], waits[i], whole.segments[-2], waits_f)
    for i in fruits:
        if ctx.lines[i] is None:
            out[i] = _measured_part(ctx, i, moves[i], 0.0, None, waits[i])
    return out


def _window(ref: PiecewiseReference, k: int) -> Any:
    from agrosim.studies.cycle_plan import Window

    return Window(0, "approach", float(ref.starts_s[k]), float(ref.ends_s[k]))


def _measured_part(
    ctx: CycleContext,
    i: int,
    move: JointMove,
    wait_s: float,
    line: Any,
    settle_s: float,
) -> FruitPart:
    segs: list[Any] = [move]
    roles = ["move"]
    if line is not None:
        if wait_s > 0:
            segs.append(ctx.hold(ctx.target(i), wait_s))
            roles.append("wait")
        segs.append(line)
        roles.append("line")
    if settle_s > 0:
        segs.append(ctx.hold(ctx.q_fruits[i], settle_s))
        roles.append("settle")
    segs += [
        ctx.hold(ctx.q_fruits[i], ctx.task.dwell_s),
        ctx.move(_rest(ctx.q_fruits[i]), _rest(ctx.q_home)),
    ]
    roles += ["dwell", "return"]
    return FruitPart(tuple(segs), tuple(roles))


def plan_baseline(
    ctx: CycleContext, engine: Any = None, progress: Progress | None = None
) -> CyclePlan:
    """The baseline: time-optimal rest-to-rest motions, then measured waits; its line slowed."""
    t0 = time.perf_counter()
    scenario = ctx.scenario("static", f"cycle ({BASELINE})")
    engine = engine if engine is not None else _default_engine()
    parts = measured_parts(ctx, range(ctx.n), scenario, engine, progress)
    plan = CyclePlan(
        BASELINE,
        ctx.task,
        scenario,
        tuple(parts[i] for i in range(ctx.n)),
        0.0,
        {"compensation": "static"},
    )
    plan = repair(ctx, plan, engine, progress)
    return replace_time(plan, time.perf_counter() - t0)


def _default_engine() -> Any:
    from agrosim.engines import get

    return get("analytic-rk4")


def replace_time(plan: CyclePlan, seconds: float) -> CyclePlan:
    """The plan with its planning time set."""
    return CyclePlan(plan.planner, plan.task, plan.scenario, plan.parts, seconds, plan.details)


def check_windows(plan: CyclePlan, result: SimulationResult) -> tuple[Array, list[Any]]:
    """(the max ‖Δp‖ of every window, the windows) of a simulated cycle."""
    windows = plan.windows()
    return window_maxima(result, windows), windows


def repair(
    ctx: CycleContext, plan: CyclePlan, engine: Any = None, progress: Progress | None = None
) -> CyclePlan:
    """Simulate the whole cycle and fix every window that breaks the tolerance, until none does.

    A fruit whose window breaks is re-planned by the measured procedure (with the plan's own
    command); a dwell whose arm has not yet settled in the whole cycle (a ring left over from
    the fruits before) gets the measured extra wait. Stops after :data:`REPAIR_ROUNDS` rounds;
    ``details["repairs"]`` lists what was done, ``details["tolerance_met"]`` the last verdict.
    """
    engine = engine if engine is not None else _default_engine()
    tol = ctx.task.tolerance_m
    repairs: list[dict[str, Any]] = list(plan.details.get("repairs", []))
    replanned: set[int] = set(plan.details.get("replanned", []))
    for round_ in range(REPAIR_ROUNDS):
        result = engine.simulate(plan.build(ctx.model))
        maxima, windows = check_windows(plan, result)
        bad = [(w, m) for w, m in zip(windows, maxima, strict=True) if m > tol]
        if progress:
            progress(f"checking the whole cycle, round {round_ + 1}")
        if not bad:
            details = {
                **plan.details,
                "repairs": repairs,
                "replanned": sorted(replanned),
                "tolerance_met": True,
            }
            return CyclePlan(plan.planner, plan.task, plan.scenario, plan.parts, 0.0, details)
        fresh = sorted({w.fruit for w, _ in bad} - replanned)
        if fresh:
            new = measured_parts(ctx, fresh, plan.scenario, engine, progress)
            for i in fresh:
                plan = plan.with_part(i, new[i])
                repairs.append({"fruit": i + 1, "action": "re-planned with measured waits"})
            replanned |= set(fresh)
            plan = _stop_at_home_before(plan, ctx, fresh)
            continue
        for w, _ in bad:
            part = plan.parts[w.fruit]
            if w.kind == "dwell":
                arrive = plan.arrival_s(w.fruit)
                extra = settle_time(result, arrive, w.end_s, tol)
                now = part.time_s("settle")
                hold = ctx.hold(ctx.q_fruits[w.fruit], now + max(extra - now, PERIOD_S))
                plan = plan.with_part(w.fruit, part.replaced("settle", hold))
                repairs.append(
                    {"fruit": w.fruit + 1, "action": f"dwell: wait {hold.duration_s:.3f} s"}
                )
            else:
                now = part.time_s("wait")
                hold = ctx.hold(ctx.target(w.fruit), max(2 * now, 0.01))
                plan = plan.with_part(w.fruit, part.replaced("wait", hold))
                repairs.append(
                    {"fruit": w.fruit + 1, "action": f"line: wait {hold.duration_s:.3f} s first"}
                )
    result = engine.simulate(plan.build(ctx.model))
    maxima, _ = check_windows(plan, result)
    details = {
        **plan.details,
        "repairs": repairs,
        "replanned": sorted(replanned),
        "tolerance_met": bool(np.all(maxima <= tol)),
    }
    return CyclePlan(plan.planner, plan.task, plan.scenario, plan.parts, 0.0, details)


def _stop_at_home_before(plan: CyclePlan, ctx: CycleContext, fruits: Sequence[int]) -> CyclePlan:
    """Stop at home around each of ``fruits`` (re-planned from rest at home, back to rest).

    The return leg before such a fruit ends at rest; the move after it starts from rest (to the
    state it was planned to reach).
    """
    for i in fruits:
        if i > 0:
            prev = plan.parts[i - 1]
            back = ctx.move(_rest(ctx.q_fruits[i - 1]), _rest(ctx.q_home))
            plan = plan.with_part(i - 1, prev.replaced("return", back))
        if i + 1 < ctx.n and i + 1 not in fruits:
            nxt = plan.parts[i + 1]
            first = nxt.segments[0]
            end = first.at(ctx.arm, np.array([first.duration_s]))
            move = ctx.move(_rest(ctx.q_home), (end[1][0], end[2][0], end[3][0]))
            plan = plan.with_part(i + 1, nxt.replaced("move", move))
    return plan

"""The baseline pick-cycle planner, and the measured procedure agrosim falls back on.

**baseline** (compliance-unaware): each segment is Ruckig's time-optimal jerk-limited motion from
rest to rest — home → approach start, the approach line, back home — and after each the arm
waits until its error is within the tolerance; the drive is commanded the IK reference with the
static-deflection compensation (without it the sag alone, up to ~4 mm, would exceed a tolerance
of 1 or 2 mm for ever). The waits are measured by simulation (:func:`measured_parts`), never
assumed; where the tolerance applies along the approach line the line is slowed down — by
whole control periods, bisected against the simulated error — until it holds there.

:func:`repair` simulates a whole cycle and fixes the fruits whose windows break the tolerance;
both planners end with it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agrosim import choices
from agrosim.engines.base import SimulationResult
from agrosim.errors import SimulationError
from agrosim.scenario import Scenario
from agrosim.scenario.segments import JointMove, PiecewiseReference
from agrosim.scenario.timing import time_line
from agrosim.studies.cycle_plan import (
    PERIOD_S,
    CycleContext,
    CyclePlan,
    FruitPart,
    Window,
    rest_state,
    settle_time,
    window_maxima,
)

Array = NDArray[np.float64]
Progress = Callable[[str], None]
"""``progress(what)``: called with a short status as a planner works (a progress display)."""
BASELINE = choices.PLANNERS[1]
LINE_SLOWDOWN_MAX = 50
"""A baseline approach line may be slowed down to at most this many times its fastest duration."""
REPAIR_ROUNDS = 6
"""Rounds of whole-cycle simulation and repair before a plan that still breaks the tolerance is
reported as it is."""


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
    moves = {i: ctx.move(rest_state(ctx.q_home), rest_state(ctx.target(i))) for i in fruits}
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


def _window(ref: PiecewiseReference, k: int) -> Window:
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
        ctx.move(rest_state(ctx.q_fruits[i]), rest_state(ctx.q_home)),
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
            back = ctx.move(rest_state(ctx.q_fruits[i - 1]), rest_state(ctx.q_home))
            plan = plan.with_part(i - 1, prev.replaced("return", back))
        if i + 1 < ctx.n and i + 1 not in fruits:
            nxt = plan.parts[i + 1]
            first = nxt.segments[0]
            end = first.at(ctx.arm, np.array([first.duration_s]))
            move = ctx.move(rest_state(ctx.q_home), (end[1][0], end[2][0], end[3][0]))
            plan = plan.with_part(i + 1, nxt.replaced("move", move))
    return plan

"""The pick-cycle study: both planners on one task, each plan checked on two engines.

Both planners (:mod:`agrosim.studies.cycle_agrosim`, :mod:`agrosim.studies.cycle_baseline`) plan
with the batched analytic engine;
their plans are then simulated whole on MuJoCo — whose error is what the cycle times are judged
by — and on the adaptive analytic engine, and the largest ‖Δp‖ of every dwell and approach line
is compared between the two (:func:`engines_agree`: within
:data:`~agrosim.choices.CYCLE_ENGINE_AGREEMENT` of each other, or within the engines' stated
pointwise agreement :data:`~agrosim.choices.ENGINE_AGREEMENT_M` where the errors themselves are
that small). :func:`cycle_summary` is ``cycle.json``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agrosim import choices
from agrosim.engines import get
from agrosim.engines.base import SimulationResult
from agrosim.plan import Plan
from agrosim.scenario import Scenario
from agrosim.scenario.task import PickTask
from agrosim.studies.cycle_agrosim import AgrosimOptions, plan_agrosim
from agrosim.studies.cycle_baseline import Progress, plan_baseline, repair
from agrosim.studies.cycle_plan import CycleContext, CyclePlan, Window, cycle_context, window_maxima

Array = NDArray[np.float64]
CHECK_ENGINES = ("mujoco", "analytic")
"""The engines every final plan is simulated on: MuJoCo judges, the analytic model checks."""
Stage = Callable[[str], None]


def engines_agree(a: float, b: float) -> bool:
    """Whether two engines' error maxima of one window agree (see the module doc)."""
    gap = abs(a - b)
    return gap <= choices.CYCLE_ENGINE_AGREEMENT * max(a, b) or gap <= choices.ENGINE_AGREEMENT_M


@dataclass(frozen=True)
class PlanCheck:
    """A plan simulated on the checking engines: every window's largest ‖Δp‖ on each."""

    plan: CyclePlan
    """The plan."""
    built: Plan = field(repr=False)
    """What the engines integrated (the drive command along the whole cycle)."""
    windows: list[Window]
    """Its windows, in time order."""
    maxima_m: dict[str, Array]
    """Engine → the largest ‖Δp‖ of each window [m]."""
    results: dict[str, SimulationResult] = field(repr=False)
    """Engine → the whole cycle's time series."""
    seconds: dict[str, float]
    """Engine → its wall time [s]."""

    def tolerance_met(self, engine: str) -> bool:
        """Every window within the task's tolerance on ``engine``."""
        return bool(np.all(self.maxima_m[engine] <= self.plan.task.tolerance_m))

    def agree(self) -> bool:
        """The engines' maxima agree in every window."""
        a, b = (self.maxima_m[e] for e in CHECK_ENGINES)
        return all(engines_agree(float(x), float(y)) for x, y in zip(a, b, strict=True))

    def largest_gap(self) -> tuple[float, float]:
        """(largest |gap| [m], largest |gap| / max [1]) between the engines over the windows."""
        a, b = (self.maxima_m[e] for e in CHECK_ENGINES)
        gap = np.abs(a - b)
        rel = gap / np.maximum(np.maximum(a, b), 1e-300)
        return float(gap.max()), float(rel.max())


def check_plan(
    plan: CyclePlan, model: str | Path | None = None, stage: Stage | None = None
) -> PlanCheck:
    """Simulate ``plan`` whole on every engine of :data:`CHECK_ENGINES`."""
    built = plan.build(model)
    windows = plan.windows()
    maxima, results, seconds = {}, {}, {}
    for name in CHECK_ENGINES:
        if stage:
            stage(f"{plan.planner} on {name}")
        t0 = time.perf_counter()
        r = get(name).simulate(built)
        seconds[name] = time.perf_counter() - t0
        results[name] = r
        maxima[name] = window_maxima(r, windows)
    return PlanCheck(plan, built, windows, maxima, results, seconds)


@dataclass(frozen=True)
class CycleStudy:
    """Both planners' plans of one task and their checks."""

    task: PickTask
    """The task."""
    context: CycleContext
    """The task resolved on the arm (limits, joint targets)."""
    agrosim: PlanCheck
    """agrosim's plan, checked."""
    baseline: PlanCheck
    """The baseline's plan, checked."""
    elapsed_s: float
    """Wall time of the whole study [s]."""


def run_cycle(
    task: PickTask,
    drive: Scenario | None = None,
    model: str | Path | None = None,
    options: AgrosimOptions | None = None,
    stage: Stage | None = None,
    progress: Progress | None = None,
) -> CycleStudy:
    """Plan ``task`` with both planners and check both plans on MuJoCo and the analytic model.

    Args:
        task: What the cycle must do.
        drive: The drive and run settings (its line is not used); default the model's drive.
        model: The arm's model file (default the shipped one).
        options: How agrosim's planner commands and times the cycle (default
            :class:`~agrosim.studies.cycle_agrosim.AgrosimOptions`).
        stage: Called with a short label as each stage starts (a progress display).
        progress: Called with a status as the planners work within a stage.

    Raises:
        WorkspaceError: a point or approach line the arm cannot follow (named).
        SimulationError: the baseline's arm does not settle within the tolerance in time.
    """
    t0 = time.perf_counter()
    if stage:
        stage("checking the task")
    ctx = cycle_context(task, drive if drive is not None else Scenario(), model)
    fast = get("analytic-rk4")
    if stage:
        stage("planning agrosim")
    a = plan_agrosim(ctx, options, fast, progress)
    if stage:
        stage("planning the baseline")
    b = plan_baseline(ctx, fast, progress)
    ca, cb = (_judged(ctx, check_plan(p, model, stage), stage, progress) for p in (a, b))
    return CycleStudy(task, ctx, ca, cb, time.perf_counter() - t0)


def _judged(
    ctx: CycleContext, check: PlanCheck, stage: Stage | None, progress: Progress | None
) -> PlanCheck:
    """The check if MuJoCo holds every window to the tolerance, else the plan repaired on MuJoCo.

    A plan MuJoCo finds outside the tolerance somewhere is repaired with MuJoCo as the measuring
    engine (:func:`~agrosim.studies.cycle_baseline.repair`) and checked again, so that the cycle
    time reported is one that MuJoCo holds to the tolerance.
    """
    judge = CHECK_ENGINES[0]
    if check.tolerance_met(judge):
        return check
    if stage:
        stage(f"{check.plan.planner}: repairing on {judge}")
    plan = repair(ctx, check.plan, get(judge), progress)
    details = {**plan.details, "repaired_on": judge}
    plan = replace(plan, planning_time_s=check.plan.planning_time_s, details=details)
    return check_plan(plan, ctx.model, stage)


def _fruit_rows(check: PlanCheck) -> list[dict[str, Any]]:
    rows = []
    for i, part in enumerate(check.plan.parts):
        row: dict[str, Any] = {"fruit": i + 1, **part.timing()}
        for kind, key in (("dwell", "max_error_dwell_m"), ("approach", "max_error_approach_m")):
            ks = [k for k, w in enumerate(check.windows) if w.fruit == i and w.kind == kind]
            row[key] = {e: float(check.maxima_m[e][ks[0]]) for e in CHECK_ENGINES} if ks else None
        rows.append(row)
    return rows


def _plan_summary(check: PlanCheck) -> dict[str, Any]:
    p = check.plan
    gap, rel = check.largest_gap()
    return {
        "cycle_time_s": p.duration_s,
        "time_per_fruit_s": p.time_per_fruit_s,
        "planning_time_s": p.planning_time_s,
        "planning_time_per_fruit_s": p.planning_time_s / p.task.n_fruits,
        "compensation": p.scenario.compensation,
        "tolerance_met": {e: check.tolerance_met(e) for e in CHECK_ENGINES},
        "engines_agree": check.agree(),
        "largest_engine_gap_m": gap,
        "largest_engine_gap_relative": rel,
        "simulation_seconds": check.seconds,
        "details": p.details,
    }


def _drive_summary(ctx: CycleContext) -> dict[str, Any]:
    """The drive the cycle ran on: the paper's k, c and reading, or a two-inertia drive."""
    two = ctx.drive.two_inertia_plant
    k, c = ctx.drive.drive_parameters(ctx.arm) if two is None else (two.k, two.c_t)
    out: dict[str, Any] = {
        "model": ctx.drive.drive_model,
        "stiffness_nm_per_rad": k.tolist(),
        "damping_nms_per_rad": c.tolist(),
        "payload_kg": ctx.drive.payload_kg,
    }
    if two is None:
        out["damper"] = ctx.drive.damper
    else:
        out["drive"] = two.to_dict()
        out["describe"] = two.describe()
    return out


def cycle_summary(study: CycleStudy) -> dict[str, Any]:
    """``cycle.json``: the cycle times, every fruit's timing and dwell errors on both engines."""
    a, b = study.agrosim, study.baseline
    ctx = study.context
    fruits = []
    for ra, rb, pos in zip(_fruit_rows(a), _fruit_rows(b), study.task.fruits_m, strict=True):
        fruits.append({**ra, "position_m": list(pos), "baseline": rb})
    return {
        "cycle_time_s": a.plan.duration_s,
        "baseline_cycle_time_s": b.plan.duration_s,
        "time_per_fruit_s": a.plan.time_per_fruit_s,
        "baseline_time_per_fruit_s": b.plan.time_per_fruit_s,
        "shorter_than_baseline": 1.0 - a.plan.duration_s / b.plan.duration_s,
        "fruits": fruits,
        "task": study.task.to_dict(ctx.arm),
        "limits_default_from": (
            f"variant {choices.CYCLE_LIMITS_VARIANT} ({choices.CYCLE_LIMITS_PROFILE} profile): "
            "its largest joint acceleration and jerk; speed 2π rad/s"
        ),
        "drive": _drive_summary(ctx),
        "engines": list(CHECK_ENGINES),
        "sample_period_s": choices.SAMPLE_PERIOD_S,
        "agrosim": _plan_summary(a),
        "baseline": _plan_summary(b),
        "elapsed_s": study.elapsed_s,
    }

"""Pick-cycle benchmark: time per fruit of agrosim's planner against the baseline's, measured.

Run: ``python benchmarks/pick_cycles.py [--fruits N] [--no-analytic]``.

The task: :func:`agrosim.scenario.task.canopy_task` — 50 canopy-like fruit positions (seed
``choices.CANOPY_SEED``: 12 clusters drawn in a fruiting wall 1.05–1.35 m in front of the arm,
0.7–1.6 m high, fruit spread 6 cm around them; picked along the row), the home point
``choices.CYCLE_HOME_M``, a dwell of ``choices.CYCLE_DWELL_S`` and an approach line of
``choices.CYCLE_APPROACH_M`` at each fruit, the default joint limits — at the tolerances
1, 2 and 5 mm (``choices.TOLERANCES_M``), for each drive: the paper's, and the two-inertia preset
(``choices.REAL_DRIVE_PRESET``: its feedforward is that drive's exact inversion, its modes the
shapers' and the step's).

For each case both planners plan the whole cycle (their wall time is the planning time), and
both plans are simulated whole on MuJoCo, which judges them: the time per fruit is the cycle
time over the number of fruits, printed with whether every dwell and approach line stayed within
the tolerance on MuJoCo. At 2 mm the plans are also simulated on the adaptive analytic engine
and every window's error compared with MuJoCo's. Then, at 2 mm, what each of agrosim's means is
worth: without entering the approach line at speed, without passing home, input shaping (ZVD)
with the static compensation instead of the feedforward, and the task without approach lines;
and both 2 mm plans run as planned with the controller's drive stiffness 10 % below and above
the true one (a model error the planners do not know of).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from agrosim import Scenario, choices
from agrosim.engines import get
from agrosim.scenario.task import canopy_task
from agrosim.studies.cycle import engines_agree
from agrosim.studies.cycle_agrosim import AgrosimOptions, plan_agrosim
from agrosim.studies.cycle_baseline import plan_baseline
from agrosim.studies.cycle_plan import CyclePlan, cycle_context, window_maxima

HEADLINE_TOLERANCE_M = 2e-3
"""The tolerance of the target and of the analytic check [m]."""
TARGET_SHORTER = 0.30
"""The target: agrosim's cycle at least this much shorter than the baseline's at 2 mm [1]."""
TARGET_PLANNING_S = 1.0
"""The target: agrosim's planning time per fruit at most this [s]."""
DRIVES = ("paper", "two-inertia preset")
"""The drives of the benchmark, in its table's order (the preset: ``choices.REAL_DRIVE_PRESET``)."""
NOT_RUN: dict[str, str] = {}
"""Drives the benchmark cannot run, with the reason printed in their rows (none now)."""


def drive_scenario(drive: str) -> Scenario:
    """The drive of one of :data:`DRIVES` as the cycle's drive scenario."""
    if drive == DRIVES[0]:
        return Scenario()
    from agrosim.studies.drives import preset

    return Scenario(drive=preset())


@dataclass(frozen=True)
class Row:
    """One drive and tolerance: both planners' time per fruit and planning time."""

    drive: str
    tolerance_m: float
    agrosim_s: float
    baseline_s: float
    agrosim_planning_s: float
    baseline_planning_s: float
    within: bool

    @property
    def ratio(self) -> float:
        """agrosim's time per fruit over the baseline's."""
        return self.agrosim_s / self.baseline_s


def mujoco_within(plan: CyclePlan, mujoco: Any) -> tuple[bool, Any]:
    """Whether every window of ``plan`` holds on MuJoCo, and the run."""
    r = mujoco.simulate(plan.build())
    return bool(np.all(window_maxima(r, plan.windows()) <= plan.task.tolerance_m)), r


def run_case(
    tolerance_m: float,
    n: int,
    options: AgrosimOptions,
    approach_m: float,
    fast: Any,
    drive: str = DRIVES[0],
):
    task = canopy_task(tolerance_m, n=n, approach_m=approach_m)
    ctx = cycle_context(task, drive_scenario(drive))
    t0 = time.perf_counter()
    a = plan_agrosim(ctx, options, fast)
    t1 = time.perf_counter()
    b = plan_baseline(ctx, fast)
    t2 = time.perf_counter()
    return a, b, (t1 - t0) / n, (t2 - t1) / n


@dataclass(frozen=True)
class Mean:
    """agrosim's planner with one of its means changed, at 2 mm on the paper drive."""

    label: str
    agrosim_s: float
    baseline_s: float
    replanned: int
    within: bool


MEANS = (
    (
        "entering the approach line from rest",
        AgrosimOptions(line_entry=False),
        choices.CYCLE_APPROACH_M,
    ),
    ("stopping at home", AgrosimOptions(blend_home=False), choices.CYCLE_APPROACH_M),
    (
        "static compensation + ZVD shaping instead of the feedforward",
        AgrosimOptions(compensation="static", shaper="zvd"),
        choices.CYCLE_APPROACH_M,
    ),
    ("the task without approach lines", AgrosimOptions(), 0.0),
)
"""(label, agrosim's options, approach line [m]) of each variation of agrosim's planner."""


def means_table(means: list[Mean], n: int) -> str:
    """The README's table of what each of agrosim's means is worth."""
    lines = [
        "| agrosim at 2 mm, paper drive | agrosim [s/fruit] | baseline [s/fruit] | "
        "agrosim / baseline | fruits re-planned by the measured procedure | within tolerance on "
        "MuJoCo |",
        "|---|---|---|---|---|---|",
    ]
    for m in means:
        lines.append(
            f"| {m.label} | {m.agrosim_s:.3f} | {m.baseline_s:.3f} | "
            f"{m.agrosim_s / m.baseline_s:.3f} | {m.replanned} of {n} | "
            f"{'yes' if m.within else 'NO'} |"
        )
    return "\n".join(lines)


MODEL_ERRORS = (0.9, 1.1)
"""The controller's drive stiffness over the true one in the model-error check [1]."""


@dataclass(frozen=True)
class Robust:
    """One planner's 2 mm plan run with the controller's stiffness off: its largest errors."""

    planner: str
    stiffness_scale: float
    dwell_m: float
    line_m: float
    tolerance_m: float


def robustness(plans: list[CyclePlan], mujoco: Any) -> list[Robust]:
    """Each plan, as planned, run on MuJoCo with the controller's drive stiffness off."""
    out = []
    for plan in plans:
        for scale in MODEL_ERRORS:
            off = replace(plan.scenario, controller_stiffness_scale=scale)
            wrong = CyclePlan(plan.planner, plan.task, off, plan.parts)
            m = window_maxima(mujoco.simulate(wrong.build()), wrong.windows())
            kinds = [w.kind for w in wrong.windows()]
            dwell = max(x for x, k in zip(m, kinds, strict=True) if k == "dwell")
            line = max((x for x, k in zip(m, kinds, strict=True) if k == "approach"), default=0.0)
            out.append(Robust(plan.planner, scale, dwell, line, plan.task.tolerance_m))
    return out


def robust_table(rows: list[Robust]) -> str:
    """The README's table of the 2 mm plans with the controller's stiffness off."""
    lines = [
        "| plan at 2 mm (paper drive), run with the controller's stiffness | largest ‖Δp‖ in a "
        "dwell [mm] | on an approach line [mm] | within 2 mm |",
        "|---|---|---|---|",
    ]
    for r in rows:
        ok = max(r.dwell_m, r.line_m) <= r.tolerance_m
        lines.append(
            f"| {r.planner}, k × {r.stiffness_scale:g} | {1e3 * r.dwell_m:.3f} | "
            f"{1e3 * r.line_m:.3f} | {'yes' if ok else 'NO'} |"
        )
    return "\n".join(lines)


def readme_table(rows: list[Row], n: int) -> str:
    """The README's block: one row per drive and tolerance."""
    lines = [
        "| drive | tolerance | agrosim [s/fruit] | baseline [s/fruit] | agrosim / baseline | "
        "planning, agrosim [s/fruit] | planning, baseline [s/fruit] | within tolerance on "
        "MuJoCo |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for d in DRIVES:
        if d in NOT_RUN:
            lines.append(f"| {d} | 1, 2, 5 mm | {NOT_RUN[d]} | | | | | |")
            continue
        for r in (r for r in rows if r.drive == d):
            lines.append(
                f"| {r.drive} | {1e3 * r.tolerance_m:g} mm | {r.agrosim_s:.3f} | "
                f"{r.baseline_s:.3f} | {r.ratio:.3f} ({100 * (1 - r.ratio):.1f} % shorter) | "
                f"{r.agrosim_planning_s:.3f} | {r.baseline_planning_s:.3f} | "
                f"{'both' if r.within else 'NO'} |"
            )
    lines.append(f"| {n} fruits, seed {choices.CANOPY_SEED} | | | | | | | |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fruits", type=int, default=choices.CANOPY_FRUITS)
    ap.add_argument("--no-analytic", action="store_true", help="skip the analytic check")
    args = ap.parse_args()
    n = args.fruits
    fast, mujoco = get("analytic-rk4"), get("mujoco")
    print(
        f"pick cycles: {n} canopy fruits (seed {choices.CANOPY_SEED}), dwell "
        f"{choices.CYCLE_DWELL_S:g} s, approach line {choices.CYCLE_APPROACH_M:g} m, home "
        f"{choices.CYCLE_HOME_M} m; default joint limits"
    )
    rows: list[Row] = []
    headline = None
    for d in DRIVES:
        if d in NOT_RUN:
            print(f"{d}: {NOT_RUN[d]}")
            continue
        for tol in choices.TOLERANCES_M:
            a, b, pa, pb = run_case(tol, n, AgrosimOptions(), choices.CYCLE_APPROACH_M, fast, d)
            ok_a, ra = mujoco_within(a, mujoco)
            ok_b, rb = mujoco_within(b, mujoco)
            row = Row(d, tol, a.time_per_fruit_s, b.time_per_fruit_s, pa, pb, ok_a and ok_b)
            rows.append(row)
            print(
                f"{d} drive, {1e3 * tol:g} mm: agrosim {row.agrosim_s:.3f} s/fruit "
                f"(planned in {pa:.3f} s/fruit), baseline {row.baseline_s:.3f} s/fruit (planned "
                f"in {pb:.3f} s/fruit): ratio {row.ratio:.3f}, {100 * (1 - row.ratio):.1f} % "
                f"shorter; within tolerance on MuJoCo: agrosim {ok_a}, baseline {ok_b}"
            )
            if tol == HEADLINE_TOLERANCE_M and d == DRIVES[0]:
                headline = (a, b, ra, rb)
    assert headline is not None
    a, b, ra, rb = headline
    if not args.no_analytic:
        analytic = get("analytic")
        for plan, r_mj in ((a, ra), (b, rb)):
            t0 = time.perf_counter()
            r_an = analytic.simulate(plan.build())
            w = plan.windows()
            m_mj, m_an = window_maxima(r_mj, w), window_maxima(r_an, w)
            agree = all(engines_agree(float(x), float(y)) for x, y in zip(m_mj, m_an, strict=True))
            gap = float(np.max(np.abs(m_mj - m_an)))
            print(
                f"2 mm, {plan.planner}: analytic engine ({time.perf_counter() - t0:.0f} s) "
                f"within tolerance {bool(np.all(m_an <= plan.task.tolerance_m))}, agrees with "
                f"MuJoCo in every window {agree} (largest gap {1e6 * gap:.3g} µm)"
            )
    paper_rows = [r for r in rows if r.drive == DRIVES[0]]
    base = paper_rows[[r.tolerance_m for r in paper_rows].index(HEADLINE_TOLERANCE_M)]
    means = [Mean("agrosim as planned", base.agrosim_s, base.baseline_s, 0, True)]
    for label, options, approach in MEANS:
        x, y, _, _ = run_case(HEADLINE_TOLERANCE_M, n, options, approach, fast)
        ok, _ = mujoco_within(x, mujoco)
        means.append(
            Mean(label, x.time_per_fruit_s, y.time_per_fruit_s, len(x.details["replanned"]), ok)
        )
    print("\nwhat agrosim's means are worth at 2 mm (paper drive):")
    print(means_table(means, n))
    robust = robustness([a, b], mujoco)
    print("\nthe 2 mm plans run with the controller's drive stiffness off (MuJoCo):")
    print(robust_table(robust))
    met = 1 - base.ratio >= TARGET_SHORTER and base.agrosim_planning_s <= TARGET_PLANNING_S
    print(
        f"\ntarget (≥ {100 * TARGET_SHORTER:g} % shorter at 2 mm, planning ≤ "
        f"{TARGET_PLANNING_S:g} s per fruit): {'met' if met else 'NOT met'} with the paper drive "
        f"({100 * (1 - base.ratio):.1f} % shorter, {base.agrosim_planning_s:.3f} s per fruit)"
    )
    print("\nREADME table:\n")
    print(readme_table(rows, n))
    print()
    print(means_table(means, n))
    print()
    print(robust_table(robust))


if __name__ == "__main__":
    main()

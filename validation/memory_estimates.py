"""How close each memory estimate is to what the run allocates (``tracemalloc``'s peak).

Run: ``python validation/memory_estimates.py``.

Every command refuses a run whose estimate exceeds the limit before allocating anything
(:mod:`agrosim.scenario.budget`), so an estimate must never be below the peak it predicts, and
should not be far above it (tests/test_budget.py asserts 1× to 4×).
"""

from __future__ import annotations

import tracemalloc

import numpy as np

from agrosim import engines
from agrosim.control import command
from agrosim.plan import build_plan
from agrosim.scenario import variant
from agrosim.studies.drives import preset


def peak(f) -> int:  # type: ignore[no-untyped-def]
    command.clear_cache()
    tracemalloc.start()
    try:
        f()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def readme_block(rows: list[tuple[str, float, float]]) -> str:
    """The README's table from (run, estimate [bytes], peak [bytes]) rows."""
    lines = ["| run | estimate [MB] | peak [MB] | estimate / peak |", "|---|---|---|---|"]
    for label, need, got in rows:
        lines.append(f"| {label} | {need / 1e6:.2f} | {got / 1e6:.2f} | {need / got:.2f} |")
    return "\n".join(lines)


def main() -> None:
    rows = []
    for drive in (None, preset()):
        fixed_step_rows(rows, drive)
    fixed_step = rows
    rows = []
    adaptive_and_command_rows(rows)
    print(readme_block(fixed_step + rows))


def fixed_step_rows(rows: list[tuple[str, float, float]], drive) -> None:  # type: ignore[no-untyped-def]
    """MuJoCo and the batched engine, one long case and a batch, with either drive."""
    kw = {} if drive is None else {"drive": drive}
    of = "" if drive is None else ", two-inertia drive"
    single = build_plan(variant("I", tail_s=20.0, **kw))
    cases = (("I", 12.0), ("III", 5.0), ("II", 18.0))
    batch = [build_plan(variant(v, tail_s=t, **kw)) for v, t in cases]
    for name in ("mujoco", "analytic-rk4"):
        e = engines.get(name)
        e.simulate(build_plan(variant("I", tail_s=0.01, **kw)))  # imports and compiled models
        for label, plans, record in (
            (f"one case, 20 s tail{of}", [single], True),
            (f"batch of 3{of}", batch, False),
        ):
            dt = e.step_for(plans[0]).timestep_s  # type: ignore[attr-defined]
            need = e.memory_bytes(plans, dt, record)[0]  # type: ignore[attr-defined]
            run = (
                (lambda e=e: e.simulate(single))
                if record
                else (lambda e=e: e.simulate_batch(batch))
            )
            rows.append((f"{name}, {label}", need, peak(run)))


def adaptive_and_command_rows(rows: list[tuple[str, float, float]]) -> None:
    """The adaptive engine, and building the compensated commands of both drives."""
    adaptive = engines.get("analytic")
    plan = build_plan(variant("III", tail_s=3.0))
    rows.append(
        (
            "analytic (DOP853), 3 s tail",
            adaptive.memory_bytes(plan),
            peak(lambda: adaptive.simulate(plan)),
        )
    )  # type: ignore[attr-defined]
    slow = {"vmax_mps": 0.05, "amax_mps2": 0.25}  # a long motion: ~26 s of torque nodes
    s = variant("III", damper="relative", compensation="feedforward", tail_s=0.01, **slow)
    # Imports; another reference, so that none of the command's cached parts is reused.
    build_plan(variant("II", damper="relative", compensation="feedforward", tail_s=0.01))
    rows.append(
        (
            f"feedforward command, relative damper, {s.duration_s:.0f} s motion",
            command.command_bytes(s),
            peak(lambda: build_plan(s)),
        )
    )
    kw = {"drive": preset(), "profile": "smooth-jerk", "compensation": "feedforward"}
    build_plan(variant("II", **kw))  # imports; another reference, so nothing cached is reused
    two = variant("III", vmax_mps=0.2, amax_mps2=1.0, tail_s=0.01, **kw)

    def build() -> None:
        plan = build_plan(two)
        plan.command.values(np.array([0.5 * two.duration_s]))  # its cells are built

    rows.append(
        (
            f"feedforward command, two-inertia drive, {two.duration_s:.1f} s motion",
            command.command_bytes(two),
            peak(build),
        )
    )


if __name__ == "__main__":
    main()

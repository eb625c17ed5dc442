"""How close each memory estimate is to what the run allocates (``tracemalloc``'s peak).

Run: ``python validation/memory_estimates.py``.

Every command refuses a run whose estimate exceeds the limit before allocating anything
(:mod:`agrosim.scenario.budget`), so an estimate must never be below the peak it predicts, and
should not be far above it (tests/test_budget.py asserts 1× to 4×).
"""

from __future__ import annotations

import tracemalloc

from agrosim import engines
from agrosim.control import command
from agrosim.plan import build_plan
from agrosim.scenario import variant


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
        lines.append(f"| {label} | {need / 1e6:.1f} | {got / 1e6:.1f} | {need / got:.2f} |")
    return "\n".join(lines)


def main() -> None:
    single = build_plan(variant("I", tail_s=20.0))
    batch = [build_plan(variant(v, tail_s=t)) for v, t in (("I", 12.0), ("III", 5.0), ("II", 18.0))]
    rows = []
    for name in ("mujoco", "analytic-rk4"):
        e = engines.get(name)
        e.simulate(build_plan(variant("I", tail_s=0.01)))  # imports and compiled models
        for label, plans, record in (
            ("one case, 20 s tail", [single], True),
            ("batch of 3", batch, False),
        ):
            dt = e.step_for(plans[0]).timestep_s  # type: ignore[attr-defined]
            need = e.memory_bytes(plans, dt, record)[0]  # type: ignore[attr-defined]
            run = (
                (lambda e=e: e.simulate(single))
                if record
                else (lambda e=e: e.simulate_batch(batch))
            )
            rows.append((f"{name}, {label}", need, peak(run)))
    adaptive = engines.get("analytic")
    plan = build_plan(variant("III", tail_s=3.0))
    rows.append(
        (
            "analytic (DOP853), 3 s tail",
            adaptive.memory_bytes(plan),
            peak(lambda: adaptive.simulate(plan)),
        )
    )  # type: ignore[attr-defined]
    s = variant("III", damper="relative", compensation="feedforward", tail_s=20.0)
    build_plan(variant("III", damper="relative", compensation="feedforward", tail_s=0.01))
    rows.append(
        (
            "feedforward command, relative damper, 20 s tail",
            command.command_bytes(s),
            peak(lambda: build_plan(s)),
        )
    )
    print(readme_block(rows))


if __name__ == "__main__":
    main()

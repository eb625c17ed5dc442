"""Reproduce benchmark: the wall time of each stage of ``agrosim reproduce``, in one run.

Run: ``python benchmarks/reproduce_stages.py [--repeat N]``.

Times every stage of :func:`agrosim.studies.reproduction.run_reproduction` as it runs, and, apart,
what the modal and input-shaping work costs: the ring fit of the claims (one damped-sine fit of
variant III's MuJoCo run) and the input-shaping study. Shares are of the whole study measured in
the same run, since these machines are shared and noisy; the fastest of ``--repeat`` runs is kept,
each with the command and IK caches cleared first.
"""

from __future__ import annotations

import argparse
import time

from agrosim import build_plan, engines, variant
from agrosim.control.command import clear_cache
from agrosim.studies.claims import braking_ring
from agrosim.studies.reproduction import STAGES, run_reproduction


def stage_times() -> tuple[dict[str, float], float]:
    marks: list[tuple[str, float]] = []
    clear_cache()  # every repeat builds its commands and IK anew
    start = time.perf_counter()
    run_reproduction(stage=lambda name: marks.append((name, time.perf_counter())))
    end = time.perf_counter()
    times = {}
    for (name, t0), (_, t1) in zip(marks, [*marks[1:], ("", end)], strict=True):
        times[name] = t1 - t0
    return times, end - start


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    best: tuple[dict[str, float], float] | None = None
    for _ in range(args.repeat):
        times, total = stage_times()
        if best is None or total < best[1]:
            best = (times, total)
    assert best is not None
    times, total = best
    plan = build_plan(variant("III"))
    run = engines.get("mujoco").simulate(plan)
    t0 = time.perf_counter()
    braking_ring(plan.nominal, run)
    ring = time.perf_counter() - t0
    print(f"agrosim reproduce, fastest of {args.repeat}: {total:.2f} s")
    for name in STAGES:
        print(f"  {name:55s} {times[name]:6.2f} s  {100 * times[name] / total:5.1f} %")
    shaping = times[STAGES[-1]]
    print(f"  of which the ring fit in 'checking the claims'        {ring:6.2f} s")
    print(
        f"modes and shaping together: {shaping + ring:.2f} s = "
        f"{100 * (shaping + ring) / total:.1f} % of the study"
    )


if __name__ == "__main__":
    main()

"""Reproduce benchmark: what each stage of ``agrosim reproduce`` costs, and what running its
independent parts beside the rest gains, measured in one run.

Run: ``python benchmarks/reproduce_stages.py [--repeat N]``.

Runs :func:`agrosim.studies.reproduction.run_reproduction` with its input-shaping and real-drive
parts in a second process (the default, :data:`agrosim.choices.REPRODUCTION_PROCESSES`) and in
one process, alternately, ``--repeat`` times each, the command and IK caches cleared before
every run; keeps the fastest of each (these machines are shared and noisy, so the one-process
run of the same session is the baseline). Prints each stage's own time (measured in the process
it ran in), the study's wall time both ways, the ratio, and the time writing the report takes
(figures, Markdown, HTML), and how many RK4 intervals and cases the batched engine ran in the
one-process run (its kernels counted as they are called). The whole command, imports included, is
``benchmarks/cli_benchmark.py``'s row against the 5 s target.
"""

from __future__ import annotations

import argparse
import tempfile
import time

from agrosim.control.command import clear_cache
from agrosim.engines import kernel, kernel_two_inertia
from agrosim.studies.reproduction import STAGES, Reproduction, run_reproduction

COUNTS = {"steps": 0, "cases": 0}
"""What the batched engine's kernels were given in this process: intervals (steps and the
breakpoints among them) and cases."""


def _counted(integrate, lengths_at: int):  # type: ignore[no-untyped-def]
    def call(*args):  # type: ignore[no-untyped-def]
        COUNTS["steps"] += args[lengths_at].size
        COUNTS["cases"] += args[0].shape[0]
        return integrate(*args)

    return call


kernel.integrate = _counted(kernel.integrate, 3)
kernel_two_inertia.integrate = _counted(kernel_two_inertia.integrate, 4)


def timed_run(processes: int) -> tuple[Reproduction, float]:
    clear_cache()  # every run builds its commands and IK anew
    start = time.perf_counter()
    study = run_reproduction(processes=processes)
    return study, time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2, help="runs each way (the fastest is kept)")
    n = ap.parse_args().repeat
    timed_run(1)  # numba's cache and the OS's file cache warm, not measured
    best: dict[int, tuple[Reproduction, float]] = {}
    counted = dict(COUNTS)
    for _ in range(n):
        for processes in (2, 1):
            before = dict(COUNTS)
            study, wall = timed_run(processes)
            if processes == 1:
                counted = {k: COUNTS[k] - before[k] for k in COUNTS}
            if processes not in best or wall < best[processes][1]:
                best[processes] = (study, wall)
    (beside, t2), (_, t1) = best[2], best[1]
    from agrosim.outputs.reproduction_report import write_reproduction

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        write_reproduction(tmp, beside)
        writing = time.perf_counter() - t0
    print(f"agrosim reproduce's study, fastest of {n} each way")
    print("| stage | own time | process |")
    print("|---|---|---|")
    for name in STAGES:
        where = "second" if name in STAGES[6:] else "first"
        print(f"| {name} | {beside.stage_s[name]:.2f} s | {where} |")
    print()
    print(f"study, two processes: {t2:.2f} s; one process: {t1:.2f} s ({t1 / t2:.2f}× faster)")
    print(f"writing the report (9 figures, Markdown, HTML, summary.json): {writing:.2f} s")
    print(
        f"the batched engine in one process: {counted['steps'] / 1e6:.2f} M RK4 intervals "
        f"of {counted['cases']:,} cases"
    )


if __name__ == "__main__":
    main()

"""Command-line benchmark: each target of the instant command line, beside a bare interpreter.

Run: ``python benchmarks/cli_benchmark.py [--repeat N]``.

Every figure is the median wall time of N fresh processes, measured in this run beside
``python -c pass`` (these machines are shared and noisy, so the bare interpreter is the
baseline). Targets: ``agrosim --help`` and argument errors within 0.3 s of the bare interpreter
(arguments are checked before MuJoCo, Pinocchio, numba, Dask or matplotlib is imported);
``agrosim simulate --variant III --out DIR`` on MuJoCo in at most 0.7 s and on the adaptive
analytic engine in at most 1.2 s, beside their floor (the imports of numpy, MuJoCo and
matplotlib and one Agg figure, in a script); ``agrosim reproduce --out DIR`` in at most 5 s
(median of ``--repeat-reproduce`` runs, 1 by default: a run takes seconds); the numba kernels
compiled once and cached (``cache=True``): a warm run (cache filled) against a cold one (an
empty ``NUMBA_CACHE_DIR``).
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PY = sys.executable
FLOOR = """
import numpy, mujoco
from matplotlib.figure import Figure
fig = Figure(figsize=(7.5, 6.5))
axes = fig.subplots(3, 1, sharex=True)
t = numpy.linspace(0, 1.1, 1101)
for ax in axes:
    ax.plot(t, numpy.sin(t))
    ax.grid(alpha=0.3)
    ax.set_ylabel("Δp [mm]")
fig.savefig({png!r}, dpi=120)
"""
"""What any ``simulate --out`` that runs MuJoCo and draws its figure with matplotlib's Agg pays
before doing anything: the three imports and one three-panel figure."""


def wall(args: list[str], env: dict[str, str] | None = None, expect: int | None = 0) -> float:
    """Wall time of one fresh process [s]."""
    t = time.perf_counter()
    r = subprocess.run(args, capture_output=True, text=True, env=env, check=False)
    took = time.perf_counter() - t
    if expect is not None and r.returncode != expect:
        raise SystemExit(f"{' '.join(args)} exited {r.returncode}: {r.stderr.strip()}")
    return took


def median(f, n: int) -> float:  # type: ignore[no-untyped-def]
    return statistics.median(f() for _ in range(n))


def readme_table(rows: list[tuple[str, str, float, bool]], bare: float) -> str:
    """The README's table from (target, required, measured [s], met) rows."""
    lines = [
        "| target | required | measured (median) | − bare | met |",
        "|---|---|---|---|---|",
    ]
    for label, required, t, ok in rows:
        lines.append(
            f"| {label} | {required} | {t:.3f} s | {t - bare:+.3f} s | {'yes' if ok else 'no'} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per figure (median)")
    parser.add_argument(
        "--repeat-reproduce", type=int, default=1, help="runs of `reproduce` (median)"
    )
    args = parser.parse_args()
    n = args.repeat
    work = Path(tempfile.mkdtemp(prefix="agrosim-cli-bench-"))
    env = {k: v for k, v in os.environ.items() if not k.startswith("AGROSIM_")}
    agrosim = [PY, "-m", "agrosim"]
    try:
        bare = median(lambda: wall([PY, "-c", "pass"]), n)
        rows = []

        def near_bare(label: str, args: list[str], expect: int) -> None:
            t = median(lambda: wall(agrosim + args, env, expect), n)
            rows.append((label, "≤ bare + 0.30 s", t, t - bare <= 0.30))

        near_bare("`agrosim --help`", ["--help"], 0)
        near_bare(
            "argument error: a value (`simulate --vmax 0 --amax 1`)",
            ["simulate", "--vmax", "0", "--amax", "1"],
            2,
        )
        near_bare(
            "argument error: a flag (`sweep … --threads 0`)",
            ["sweep", "--vmax", "1", "--amax-ratio", "5", "--threads", "0", "--out", str(work)],
            2,
        )
        bad = work / "bad.toml"
        bad.write_text("vmax_mps = 'fast'\namax_ratio = 5.0\n")
        near_bare(
            "argument error: a file (`sweep --grid bad.toml`)",
            ["sweep", "--grid", str(bad), "--out", str(work / "o")],
            2,
        )
        near_bare(
            "argument error: a model (`--model /nonexistent.xml reproduce`)",
            ["--model", "/nonexistent.xml", "reproduce", "--out", str(work / "o")],
            2,
        )
        floor = work / "floor.py"
        floor.write_text(FLOOR.format(png=str(work / "floor.png")))
        floor_t = median(lambda: wall([PY, str(floor)], env), n)
        out = work / "III"
        t = median(
            lambda: wall([*agrosim, "simulate", "--variant", "III", "--out", str(out)], env), n
        )
        rows.append(("`simulate --variant III --out DIR` (MuJoCo)", "≤ 0.70 s", t, t <= 0.70))
        out_an = work / "III-analytic"
        analytic = [*agrosim, "simulate", "--variant", "III", "--engine", "analytic"]
        t = median(lambda: wall([*analytic, "--out", str(out_an)], env), n)
        rows.append(("`simulate … --engine analytic --out DIR`", "≤ 1.20 s", t, t <= 1.20))
        rows.append(
            ("… their floor: import numpy, mujoco, matplotlib; one Agg figure", "—", floor_t, True)
        )
        out_rep = work / "reproduce"
        reproduce = [*agrosim, "reproduce", "--quiet", "--out", str(out_rep)]
        t = median(lambda: wall(reproduce, env), args.repeat_reproduce)
        rows.append(("`reproduce --out DIR` (the whole study)", "≤ 5.00 s", t, t <= 5.0))
        rk4 = [*agrosim, "simulate", "--variant", "III", "--engine", "analytic-rk4"]
        colds, warms = [], []
        for _ in range(n):
            cache = Path(tempfile.mkdtemp(prefix="numba-", dir=work))
            with_cache = {**env, "NUMBA_CACHE_DIR": str(cache)}
            colds.append(wall(rk4, with_cache))
            warms.append(wall(rk4, with_cache))
            shutil.rmtree(cache)
        cold, warm = statistics.median(colds), statistics.median(warms)
        rows.append(
            ("`simulate … --engine analytic-rk4`, cold (empty numba cache)", "—", cold, True)
        )
        rows.append(
            ("… warm (kernels cached by the cold run)", "≤ cold / 4", warm, warm <= cold / 4)
        )
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"bare interpreter (`python -c pass`): {bare:.3f} s (median of {n})")
    print()
    print(readme_table(rows, bare))


if __name__ == "__main__":
    main()

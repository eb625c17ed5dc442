"""The README's pick-cycle figures: the benchmark's tables as it prints them, the prose's
numbers from those tables, the settings it names from the code."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

from agrosim import choices

ROOT = Path(__file__).resolve().parents[1]


def _module(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up while it loads
    spec.loader.exec_module(module)
    return module


def _block(name: str) -> str:
    readme = (ROOT / "README.md").read_text()
    found = re.search(rf"<!-- {name}:start -->\n(.*?)\n<!-- {name}:end -->", readme, re.S)
    assert found is not None, f"README has no {name} block"
    return found.group(1)


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


BENCH = _module(ROOT / "benchmarks" / "pick_cycles.py")


def _rows():
    rows, n = [], None
    for line in _block("cycles").splitlines()[2:]:
        c = _cells(line)
        if c[0].endswith("fruits, seed " + str(choices.CANOPY_SEED)):
            n = int(c[0].split()[0])
        elif c[0] not in BENCH.NOT_RUN:
            rows.append(
                BENCH.Row(
                    c[0],
                    1e-3 * float(c[1].removesuffix(" mm")),
                    float(c[2]),
                    float(c[3]),
                    float(c[5]),
                    float(c[6]),
                    c[7] == "both",
                )
            )
    return rows, n


def test_benchmark_table_is_in_the_format_the_benchmark_prints():
    rows, n = _rows()
    assert n == choices.CANOPY_FRUITS
    ran = [d for d in BENCH.DRIVES if d not in BENCH.NOT_RUN]
    assert [(r.drive, r.tolerance_m) for r in rows] == [
        (d, t) for d in ran for t in choices.TOLERANCES_M
    ]
    # agrosim / baseline as printed is the ratio of the printed times (to their rounding)
    for line, r in zip(_block("cycles").splitlines()[2:], rows, strict=False):
        printed = float(_cells(line)[4].split()[0])
        assert abs(printed - r.agrosim_s / r.baseline_s) < 1e-3
    rebuilt = BENCH.readme_table(rows, n).splitlines()
    for mine, theirs in zip(rebuilt, _block("cycles").splitlines(), strict=True):
        a, b = _cells(mine), _cells(theirs)
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            if "% shorter" in y:  # recomputed from the rounded times: the last digits may move
                assert x.split()[0][:-1] == y.split()[0][:-1]
            else:
                assert x == y


def test_means_table_is_in_the_format_the_benchmark_prints():
    block = _block("cycles-means")
    means = []
    for line in block.splitlines()[2:]:
        c = _cells(line)
        means.append(
            BENCH.Mean(c[0], float(c[1]), float(c[2]), int(c[4].split()[0]), c[5] == "yes")
        )
    assert [m.label for m in means[1:]] == [label for label, _, _ in BENCH.MEANS]
    rebuilt = BENCH.means_table(means, choices.CANOPY_FRUITS).splitlines()
    assert rebuilt[:2] == block.splitlines()[:2]
    for mine, theirs in zip(rebuilt[2:], block.splitlines()[2:], strict=True):
        a, b = _cells(mine), _cells(theirs)
        assert a[:3] == b[:3] and a[4:] == b[4:]
        assert abs(float(a[3]) - float(b[3])) <= 1e-3  # the ratio of the rounded times


def test_prose_quotes_the_benchmark_s_figures():
    readme = " ".join((ROOT / "README.md").read_text().split())
    pct = {}
    for line in _block("cycles").splitlines()[2:]:
        c = _cells(line)
        if c[1].endswith(" mm") and c[0] == "paper":
            pct[c[1]] = re.search(r"\(([\d.]+) % shorter\)", c[4]).group(1)
    sentence = (
        f"At 2 mm agrosim's cycle is {pct['2 mm']} % shorter than the baseline's — short of the "
        f"{100 * BENCH.TARGET_SHORTER:g} % this study set out to reach — at 1 mm {pct['1 mm']} %, "
        f"at 5 mm {pct['5 mm']} %."
    )
    assert sentence in readme
    without = _cells(_block("cycles-means").splitlines()[-1])
    assert f"(without approach lines the ratio is {without[3]})" in readme


def test_readme_names_the_benchmark_s_settings():
    readme = " ".join((ROOT / "README.md").read_text().split())
    _, y, z = choices.CANOPY_WALL_M
    assert (
        f"fruiting wall {y[0]:g}–{y[1]:g} m in front of the arm, {z[0]:g}–{z[1]:g} m high" in readme
    )
    home = ", ".join(f"{v:g}" for v in choices.CYCLE_HOME_M)
    assert f"the home point ({home}) m, a dwell of {choices.CYCLE_DWELL_S:g} s" in readme
    assert f"an approach line of {choices.CYCLE_APPROACH_M:g} m at each fruit" in readme
    assert f"{choices.CANOPY_FRUITS} canopy-like fruit" in readme
    assert f"(within {100 * choices.CYCLE_ENGINE_AGREEMENT:g} %, or within the engines' " in readme
    assert f"{1e6 * choices.ENGINE_AGREEMENT_M:g} µm pointwise agreement" in readme


def _robust():
    rows = []
    for line in _block("cycles-robust").splitlines()[2:]:
        c = _cells(line)
        planner, scale = c[0].split(", k × ")
        rows.append(
            BENCH.Robust(planner, float(scale), 1e-3 * float(c[1]), 1e-3 * float(c[2]), 2e-3)
        )
    return rows


def test_robustness_table_is_in_the_format_the_benchmark_prints():
    rows = _robust()
    assert sorted({r.stiffness_scale for r in rows}) == sorted(BENCH.MODEL_ERRORS)
    assert {r.planner for r in rows} == set(choices.PLANNERS)
    assert BENCH.robust_table(rows) == _block("cycles-robust")


def test_robustness_prose_quotes_the_table():
    readme = " ".join((ROOT / "README.md").read_text().split())
    rows = _robust()
    worst = {
        p: max(max(r.dwell_m, r.line_m) for r in rows if r.planner == p) for p in choices.PLANNERS
    }
    assert f"at most {1e3 * worst['agrosim']:.3f} mm" in readme
    assert f"up to {1e3 * worst['baseline']:.3f} mm" in readme

"""The README's guarantees: its tables are what the scripts print, its numbers the code's."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

from agrosim import choices

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _module(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _block(name: str) -> str:
    found = re.search(rf"<!-- {name}:start -->\n(.*?)\n?<!-- {name}:end -->", README, re.S)
    assert found is not None, f"README has no {name} block"
    return found.group(1).strip("\n")


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def test_step_table_is_what_step_accuracy_prints_and_meets_the_criteria():
    script = _module(ROOT / "validation" / "step_accuracy.py")
    block = _block("steps")
    worst = {}
    for line, method in zip(block.splitlines()[2:], script.METHOD_LABELS, strict=True):
        worst[method] = dict(zip(script.RATES, map(float, _cells(line)[1:]), strict=True))
    assert script.readme_block(worst) == block
    # Each criterion is the largest measured h·|λ| whose worst gap is below 1e-3.
    assert script.largest_meeting(worst["analytic-rk4"]) == choices.RK4_MAX_STEP_RATE
    assert script.largest_meeting(worst["MuJoCo RK4"]) == choices.MUJOCO_RK4_MAX_STEP_RATE


def test_memory_table_is_what_memory_estimates_prints_and_holds_the_bounds():
    script = _module(ROOT / "validation" / "memory_estimates.py")
    block = _block("memory")
    rows = []
    for line in block.splitlines()[2:]:
        label, need, got, ratio = _cells(line)
        rows.append((label, 1e6 * float(need), 1e6 * float(got)))
        assert 1.0 <= float(ratio) <= 4.0, line  # what tests/test_budget.py asserts
        assert abs(float(ratio) - float(need) / float(got)) <= 0.01, line  # rounding only
    rendered = script.readme_block(rows).splitlines()
    assert [_cells(x)[:3] for x in rendered] == [_cells(x)[:3] for x in block.splitlines()]


def test_cli_table_is_what_the_benchmark_prints():
    script = _module(ROOT / "benchmarks" / "cli_benchmark.py")
    block = _block("cli")
    rows, bare = [], None
    for line in block.splitlines()[2:]:
        label, required, measured, minus, met = _cells(line)
        t = float(measured.removesuffix(" s"))
        bare = t - float(minus.removesuffix(" s"))
        rows.append((label, required, t, met == "yes"))
    assert rows and bare is not None
    rendered = script.readme_table(rows, round(bare, 3))
    assert [_cells(x)[:3] for x in rendered.splitlines()] == [
        _cells(x)[:3] for x in block.splitlines()
    ]


def test_the_readme_states_the_codes_limits_and_criteria():
    assert f"**{choices.MAX_MEMORY_BYTES / 2**30:g} GiB**" in README
    assert f"**{choices.MAX_ADAPTIVE_STEPS:,} steps**".replace(",", " ") in README
    assert f"{choices.MAX_MEMORY_ENV}" in README and f"{choices.MAX_ADAPTIVE_STEPS_ENV}" in README
    assert f"h·|λ| ≤ {choices.MUJOCO_RK4_MAX_STEP_RATE:g} and the batched" in README
    assert f"h·|λ| ≤ {choices.RK4_MAX_STEP_RATE:g} (MuJoCo" in README
    assert f"h·|λ| ≤ {choices.MUJOCO_FIRST_ORDER_MAX_STEP_RATE:g} (stability)" in README
    assert f"|λ| T / {choices.ADAPTIVE_RADIANS_PER_STEP:g} steps" in README
    assert f"{choices.PATH_MODE_SAMPLES} poses along the path" in README
    assert f"more than {100 * choices.DEFLECTION_WARNING_FRACTION:g} % of the reach" in README

"""The README's figures from the validation script: the table and sentence it prints."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

from agrosim.choices import ENGINE_AGREEMENT_M

ROOT = Path(__file__).resolve().parents[1]


def _module(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _block(name: str) -> str:
    readme = (ROOT / "README.md").read_text()
    found = re.search(rf"<!-- {name}:start -->\n(.*?)\n<!-- {name}:end -->", readme, re.S)
    assert found is not None, f"README has no {name} block"
    return found.group(1)


def test_engine_agreement_block_is_what_the_script_renders_from_its_table():
    """The table's gaps, rendered back by the script, give the README's block word for word:
    the derived figures (halving ratio, step needed) follow from the table, the format is the
    script's, and the tolerance is the one the tests assert."""
    script = _module(ROOT / "validation" / "engine_agreement.py")
    block = _block("agreement")
    rows = [line for line in block.splitlines() if line.startswith("| ") and "µm" in line]
    gaps = {}
    for line in rows:
        name, *cells = [c.strip() for c in line.strip("|").split("|")]
        for dt, cell in zip(script.STEPS_S, cells, strict=True):
            gaps[(name, dt)] = 1e-6 * float(cell.removesuffix(" µm"))
    assert [r.split("|")[1].strip() for r in rows] == list(script.INTEGRATORS)
    assert script.readme_block(gaps) == block
    assert gaps[("RK4", 2.5e-4)] < ENGINE_AGREEMENT_M


def test_benchmark_table_is_in_the_format_the_benchmark_prints():
    """The README's benchmark table, its measured values read back, is what the script renders:
    same figures, labels, formats and targets (the values themselves are this machine's)."""
    script = _module(ROOT / "benchmarks" / "sweep_benchmark.py")
    block = _block("benchmark")
    rows = block.splitlines()[2:]
    assert len(rows) == len(script.README_ROWS)
    figures = {}
    for (key, *_), row in zip(script.README_ROWS, rows, strict=True):
        measured = row.strip("|").split("|")[1]
        values = [float(x) for x in re.findall(r"[-+]?\d+(?:\.\d+)?(?:e\d+)?", measured)]
        figures[key] = tuple(values) if len(values) > 1 else values[0]
    cases = int(re.match(r"\| ([\d ]+) cases", rows[-1]).group(1).replace(" ", ""))
    assert script.readme_table(figures, cases) == block


def test_engine_agreement_block_is_what_the_script_measures_now():
    script = _module(ROOT / "validation" / "engine_agreement.py")
    assert script.readme_block(script.measure()) == _block("agreement")


def test_readme_settings_are_the_code_s():
    """Settings the README's prose names are the values the code and the tests use."""
    from agrosim.choices import FEEDBACK_GAIN, MUJOCO_TIMESTEP_S
    from agrosim.studies.audit import AGREEMENT_REL

    readme = (ROOT / "README.md").read_text()
    assert f"θ_cmd = θ_ff + {FEEDBACK_GAIN:g} (θ_ref − θ)" in readme

    def sci(x: float) -> str:
        return f"{x:.0e}".replace("e-0", "e-")

    assert f"checked against Pinocchio to {sci(AGREEMENT_REL)})" in readme
    sweep = _module(ROOT / "tests" / "test_sweep.py")
    assert f"maxima to {sci(sweep.REL)} relative of each other" in readme
    bench = _module(ROOT / "benchmarks" / "sweep_benchmark.py")
    cases = bench.cases(256)
    speeds = {s.vmax_mps for s in cases}
    stiffnesses = {s.stiffness_nm_per_rad for s in cases}
    assert f"({len(cases)} cases on variant III's path" in readme
    assert f"{len(speeds)} speeds × {len(stiffnesses)} stiffnesses" in readme
    assert f"{bench.DT * 1e3:g} ms steps" in readme and bench.DT == MUJOCO_TIMESTEP_S

"""The README's commands and numbers are the ones the project runs and prints now."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from agrosim.cli import main

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _bash_blocks() -> list[str]:
    return re.findall(r"```bash\n(.*?)\n```", README, flags=re.S)


def test_readme_has_two_setup_commands_and_ci_runs_the_test_one():
    blocks = _bash_blocks()
    assert len(blocks) == 2
    ci = (ROOT / ".ci" / "run").read_text()
    assert blocks[1].strip() in ci


SIMULATE_EXAMPLES = re.findall(
    r"```console\n\$ agrosim (simulate .*?)\n(.*?)\n```", README, flags=re.S
)


def test_readme_has_the_paper_and_the_real_drive_examples():
    assert len(SIMULATE_EXAMPLES) == 2
    assert "--drive models/drives/servo_harmonic.toml" in SIMULATE_EXAMPLES[1][0]


@pytest.mark.parametrize("example", SIMULATE_EXAMPLES, ids=["paper drive", "real drive"])
def test_readme_example_output_is_what_the_code_prints(capsys, tmp_path, example):
    command, output = example
    args = command.split()
    if "--out" in args:
        args[args.index("--out") + 1] = str(tmp_path / "III")
    assert main(args) == 0
    printed = capsys.readouterr().out.replace(str(tmp_path / "III"), "results/III")
    assert printed.strip() == output.strip()


def test_readme_python_examples_run(capsys):
    first, segment = re.findall(r"```python\n(.*?)\n```", README, flags=re.S)
    exec(compile(first, "README.md", "exec"), {})
    printed = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in printed] == ["mujoco", "analytic", "analytic-rk4"]
    exec(compile(segment, "README.md", "exec"), {})
    line = capsys.readouterr().out.strip()
    residual = float(line.split("= ")[-1].split()[0])
    assert line.startswith("T = ") and residual < 1e-6  # the feedforward follows the segment


def test_readme_modes_example_is_what_the_code_prints(capsys):
    # Every line as printed, but for the finite-difference gap (rounding-level, ~1e-11, and so
    # platform-dependent in its last digits): there both must be below the 1e-6 requirement.
    block = re.search(r"```console\n\$ agrosim (modes .*?)\n(.*?)\n```", README, flags=re.S)
    assert block is not None
    assert main(block.group(1).split()) == 0
    printed = capsys.readouterr().out.strip().splitlines()
    shown = block.group(2).strip().splitlines()
    assert len(printed) == len(shown)
    gap = re.compile(r"agrees to (\S+) ")
    for p, s in zip(printed, shown, strict=True):
        if gap.search(s):
            assert float(gap.search(s).group(1)) < 1e-6  # type: ignore[union-attr]
            assert float(gap.search(p).group(1)) < 1e-6  # type: ignore[union-attr]
            assert gap.sub("", p) == gap.sub("", s)
        else:
            assert p == s

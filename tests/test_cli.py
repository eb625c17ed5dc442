"""The command line: outputs, the printed table, and one-line errors with exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from agrosim.cli import main


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "agrosim.cli", *args], capture_output=True, text=True, check=False
    )


def test_simulate_variant_iii_writes_its_files(tmp_path):
    out = tmp_path / "run"
    r = run("simulate", "--variant", "III", "--engine", "mujoco", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "max |Δp| during motion" in r.stdout
    assert sorted(p.name for p in out.iterdir()) == [
        ".agrosim-run.json",  # the manifest: what the folder holds, and which command wrote it
        "errors.png",
        "summary.json",
        "timeseries.csv",
    ]
    s = json.loads((out / "summary.json").read_text())
    for key in (
        "engine",
        "scenario",
        "duration_s",
        "max_abs_error_motion_m",
        "max_abs_error_all_m",
        "final_error_m",
    ):
        assert key in s
    assert s["engine"] == "mujoco" and s["scenario"]["vmax_mps"] == 3.71
    assert s["scenario"]["stiffness_nm_per_rad"] == [25000.0] * 3
    assert s["duration_s"] == pytest.approx(0.6, rel=1e-3)
    header = (out / "timeseries.csv").read_text().splitlines()[0]
    assert header.startswith("t_s,p_cmd_x_m") and header.endswith("theta3_rad")


def test_scenario_file_and_flag_override(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text('variant = "II"\ndamper = "absolute"\ntail_s = 0.1\n')
    assert main(["simulate", "--scenario", str(f), "--tail", "0.2"]) == 0
    assert "damper absolute" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--vmax", "0", "--amax", "1"], "vmax = 0.0 m/s"),
        (["--vmax", "nan", "--amax", "1"], "vmax = nan"),
        (["--variant", "III", "--tail", "-1"], "tail = -1.0 s"),
        (["--variant", "III", "--stiffness", "0"], "stiffness = 0.0"),
        (["--variant", "I", "--end", "3", "0", "1"], "reachable distances are 0 to 2 m"),
        (["--variant", "IV"], "invalid choice: 'IV'"),
        (["--vmax", "1"], "give --variant"),
    ],
)
def test_bad_input_is_one_line_exit_2(args, needle):
    r = run("simulate", *args)
    assert r.returncode == 2
    assert needle in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "Traceback" not in r.stderr


def test_output_path_that_is_a_file(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    r = run("simulate", "--variant", "III", "--out", str(f))
    assert r.returncode == 2 and "is a file" in r.stderr
    assert f.read_text() == "x"


def test_failed_run_leaves_no_output(tmp_path):
    out = tmp_path / "never"
    r = run("simulate", "--variant", "I", "--end", "0", "0", "1", "--out", str(out))
    assert r.returncode == 2 and "base axis" in r.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == []

"""The command line: outputs, the printed table, and one-line errors with exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from agrosim.cli import main

ROOT_DRIVE = Path(__file__).resolve().parents[1] / "models" / "drives" / "servo_harmonic.toml"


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


def test_simulate_with_a_drive_file_prints_and_writes_the_drive_report(tmp_path):
    out = tmp_path / "run"
    r = run(
        "simulate", "--variant", "III", "--drive", "models/drives/servo_harmonic.toml",
        "--out", str(out),
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    for row in ("peak |τ_m| [N·m]", "clip active [% of motion]", "peak motor speed [rad/s]"):
        assert row in r.stdout
    s = json.loads((out / "summary.json").read_text())
    for key in ("peak_motor_torque_nm", "saturated_fraction", "peak_motor_speed_radps"):
        assert len(s["drive"][key]) == 3
    assert s["settings"]["drive"]["model"] == "two-inertia"
    header = (out / "timeseries.csv").read_text().splitlines()[0]
    assert header.endswith("motor1_rad,motor2_rad,motor3_rad,tau_m1_nm,tau_m2_nm,tau_m3_nm")


def test_a_drive_file_with_other_numbers_runs_the_same(tmp_path):
    text = (
        (ROOT_DRIVE)
        .read_text()
        .replace(
            "torque_limit_nm = [333.0, 333.0, 157.0]", "torque_limit_nm = [200.0, 250.0, 60.0]"
        )
    )
    f = tmp_path / "weak.toml"
    f.write_text(text)
    r = run("simulate", "--variant", "III", "--drive", str(f), "--engine", "analytic-rk4")
    assert r.returncode == 0, r.stderr
    clipped = r.stdout.split("clip active [% of motion]")[1].split()[:3]
    assert all(float(x) > 30 for x in clipped), r.stdout


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--drive", "nope.toml"], "drive 'nope.toml' is not 'paper', a preset"),
        (["--drive", "servo_harmonic", "--damper", "relative"], "--damper is the paper drive's"),
        (["--drive", "servo_harmonic", "--compensation", "feedforward"], "use --profile"),
        (["--jmax", "100"], "applies to the scurve and smooth-jerk profiles"),
        (
            ["--drive", "servo_harmonic", "--profile", "smooth-jerk", "--compensation", "feedback"],
            "MuJoCo cannot realise link-side feedback",
        ),
    ],
)
def test_bad_drive_input_is_one_line_exit_2(args, needle):
    r = run("simulate", "--variant", "III", *args)
    assert r.returncode == 2
    assert needle in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_a_torque_limit_below_the_static_need_is_one_line(tmp_path):
    f = tmp_path / "tiny.toml"
    f.write_text(
        ROOT_DRIVE.read_text().replace(
            "torque_limit_nm = [333.0, 333.0, 157.0]", "torque_limit_nm = [333.0, 50.0, 157.0]"
        )
    )
    r = run("simulate", "--variant", "III", "--drive", str(f), "--out", str(tmp_path / "never"))
    assert r.returncode == 2 and "joint 2 needs" in r.stderr and "torque limit 50 N·m" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "never").exists()


def test_sweep_with_a_drive_writes_its_report_columns(tmp_path):
    out = tmp_path / "sweep"
    r = run(
        "sweep", "--vmax", "3.0", "3.71", "--amax-ratio", "5", "--drive", "servo_harmonic",
        "--engine", "analytic-rk4", "--out", str(out), "--quiet",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert {"peak_motor_torque_nm_1", "saturated_fraction_3", "peak_motor_speed_radps_2"} <= set(
        header
    )

"""Bad input: one clear line, exit code 2, no traceback, nothing half-written."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from agrosim.model import model_path


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "agrosim.cli", *args],
        capture_output=True,
        text=True,
        check=False,
        cwd=cwd,
    )


def assert_one_line_error(r: subprocess.CompletedProcess[str], needle: str) -> None:
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("agrosim: error: ")
    assert needle in lines[0], lines[0]
    assert "Traceback" not in r.stderr


@pytest.fixture()
def short_link_model(tmp_path):
    """The arm with l3 = 0.6 m, so the workspace has a hole of radius 0.4 m around the shoulder."""
    text = model_path().read_text()
    text = text.replace('<site name="P" pos="1 0 0"', '<site name="P" pos="0.6 0 0"')
    text = text.replace(
        '<inertial pos="0.5 0 0" mass="5.3" diaginertia="1e-6 0.442 0.442"/>\n'
        '          <joint name="joint3"',
        '<inertial pos="0.3 0 0" mass="5.3" diaginertia="1e-6 0.442 0.442"/>\n'
        '          <joint name="joint3"',
    )
    f = tmp_path / "short.xml"
    f.write_text(text)
    return f


CASES = [
    (["--variant", "I", "--end", "2", "2", "1"], "reachable distances are 0 to 2 m"),
    (
        ["--variant", "I", "--start", "0.5", "0.5", "0.5", "--end", "-0.5", "-0.5", "0.5"],
        "from the base axis",
    ),
    (
        ["--vmax", "1", "--amax", "5", "--start", "0.5", "0", "1", "--end", "2", "0", "1"],
        "singular pose (arm stretched)",
    ),
    (["--vmax", "-1", "--amax", "5"], "vmax = -1.0 m/s is not allowed"),
    (["--vmax", "inf", "--amax", "5"], "vmax = inf m/s is not allowed"),
    (["--vmax", "1", "--amax", "0"], "amax = 0.0 m/s² is not allowed"),
    (["--variant", "I", "--stiffness", "-5"], "stiffness = -5.0 N·m/rad is not allowed"),
    (["--variant", "I", "--damping-coefficient", "nan"], "damping coefficient = nan"),
    (["--variant", "I", "--tail", "0"], "tail = 0.0 s is not allowed"),
    (["--variant", "I", "--start", "nan", "0.5", "0"], "must be finite"),
    (["--variant", "I", "--end", "inf", "0.5", "0"], "must be finite"),
    (["--variant", "V"], "invalid choice: 'V'"),
    (["--vmax", "15", "--amax", "200", "--strict"], "joint 1 is commanded 11.981 rad/s"),
]


@pytest.mark.parametrize(("args", "needle"), CASES)
def test_bad_simulate_input(tmp_path, args, needle):
    out = tmp_path / "out"
    r = run("simulate", *args, "--out", str(out))
    assert_one_line_error(r, needle)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # not even a temporary folder left behind


def test_point_in_the_hole_around_the_shoulder(short_link_model):
    r = run(
        "--model",
        str(short_link_model),
        "simulate",
        "--vmax",
        "1",
        "--amax",
        "5",
        "--start",
        "0.1",
        "0.1",
        "1.0",
        "--end",
        "0.8",
        "0.2",
        "1.0",
    )
    assert_one_line_error(r, "reachable distances are 0.4 to 1.6 m")


def test_joint_speed_warning_names_joint_time_and_speed():
    r = run("simulate", "--vmax", "15", "--amax", "200", "--tail", "0.05")
    assert r.returncode == 0
    warnings = r.stderr.strip().splitlines()
    assert warnings[0] == (
        "agrosim: warning: joint 1 is commanded 11.981 rad/s (from t = "
        "0.03018 s), above the paper's limit of 2π = 6.2832 rad/s"
    )
    assert any("joint 2" in w for w in warnings)


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        ("vmax_mps = 1.0\namax_mps2 = ", "is not valid TOML"),
        ('variant = "I"\nspeed = 2.0\n', "unknown key(s) speed"),
        ('vmax_mps = "fast"\namax_mps2 = 2.0\n', "vmax = 'fast' must be a number"),
        ('variant = "IV"\n', "variant 'IV' is unknown"),
        ('variant = "I"\nstart_m = [1.0, 2.0]\n', "must be 3 numbers"),
        ('variant = "I"\ndamper = 3\n', "damper = 3 must be a string"),
        ('variant = "I"\ndamper = "viscous"\n', "damper = 'viscous' is unknown"),
    ],
)
def test_bad_scenario_file(tmp_path, content, needle):
    f = tmp_path / "s.toml"
    f.write_text(content)
    assert_one_line_error(run("simulate", "--scenario", str(f)), needle)


def test_missing_scenario_file(tmp_path):
    assert_one_line_error(
        run("simulate", "--scenario", str(tmp_path / "no.toml")), "cannot be read"
    )


def test_missing_and_malformed_model(tmp_path):
    assert_one_line_error(
        run("--model", str(tmp_path / "no.xml"), "simulate", "--variant", "I"), "does not exist"
    )
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody>")
    r = run("--model", str(bad), "simulate", "--variant", "I", "--engine", "analytic")
    assert_one_line_error(r, "is not valid MJCF")


def test_unwritable_output(tmp_path):
    f = tmp_path / "file"
    f.write_text("keep")
    assert_one_line_error(run("simulate", "--variant", "III", "--out", str(f)), "is a file")
    assert f.read_text() == "keep"
    r = run("simulate", "--variant", "III", "--out", "/proc/agrosim/out")
    assert_one_line_error(r, "cannot be written")


def test_a_step_too_large_for_the_arm_is_refused_in_one_line_with_the_step_that_would_do():
    r = run("simulate", "--variant", "III", "--stiffness", "1e9", "--timestep", "0.001")
    assert_one_line_error(r, "the step 0.001 s is too large for MuJoCo's RK4")
    assert "give --timestep 7.69231e-06" in r.stderr  # 1 ms / 130: h·|λ| ≤ 0.2, |λ| = 2.58e4 1/s

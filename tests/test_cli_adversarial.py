"""Inputs an adversary tried through the command line, and the answer each class must get.

Files with a key missing or of the wrong kind, grids too large to build, output folders that
are links to nothing or to each other, ``--force`` beside a user's file of a run's name, and pick
tasks with limits far outside what the trajectory generator can time.
"""

from __future__ import annotations

import os

import pytest

from clirun import assert_one_line_error, run

TASK = """[task]
home_m = [0.6, 0.4, 0.6]
fruits_m = [[0.3, 1.2, 1.0]]
dwell_s = {dwell}
tolerance_m = 0.002
{limits}
"""


def test_a_grid_file_without_its_swept_speeds_names_the_key(tmp_path):
    f = tmp_path / "g.toml"
    f.write_text("amax_ratio = 5\n")
    line = assert_one_line_error(
        run("sweep", "--grid", str(f), "--out", str(tmp_path / "o")), "vmax_mps is missing"
    )
    assert "g.toml" in line
    assert not (tmp_path / "o").exists()


def test_a_grid_file_too_large_to_build_is_refused_before_building_it(tmp_path):
    def values(n: int, lo: float, hi: float) -> str:
        return "[" + ", ".join(str(lo + (hi - lo) * i / (n - 1)) for i in range(n)) + "]"

    f = tmp_path / "big.toml"
    f.write_text(
        f"vmax_mps = {values(100, 0.1, 1.0)}\namax_mps2 = {values(100, 1.0, 5.0)}\n"
        f"stiffness_nm_per_rad = {values(100, 2e4, 3e4)}\npayload_kg = {values(10, 0.0, 1.0)}\n"
    )
    r = run("sweep", "--grid", str(f), "--out", str(tmp_path / "o"), capped=True, timeout=60)
    line = assert_one_line_error(r, "a sweep of 10,000,000 cases")
    assert "sweep fewer values" in line
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "point", ["[true, 1.0, 1.0]", '["0.3", "1.25", "1e0"]'], ids=["bool", "strings"]
)
def test_coordinates_that_are_not_numbers_are_refused(tmp_path, point):
    f = tmp_path / "s.toml"
    f.write_text(f"start_m = {point}\n")
    assert_one_line_error(run("simulate", "--scenario", str(f)), "must be 3 numbers x y z in m")


def test_force_never_replaces_a_users_file_of_a_runs_name(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "summary.json").write_text("precious\n")
    (out / "notes.txt").write_text("mine\n")
    (out / "errors.png").mkdir()
    (out / "errors.png" / "important.dat").write_text("data\n")
    args = ("simulate", "--variant", "I", "--tail", "0.05", "--out", str(out))
    assert_one_line_error(run(*args), "--force")
    line = assert_one_line_error(run(*args, "--force"), "which no agrosim run wrote")
    assert "errors.png" in line and "summary.json" in line
    assert (out / "summary.json").read_text() == "precious\n"
    assert (out / "errors.png" / "important.dat").read_text() == "data\n"
    assert sorted(p.name for p in out.iterdir()) == ["errors.png", "notes.txt", "summary.json"]


def test_force_writes_beside_a_users_files_of_other_names(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")
    r = run("simulate", "--variant", "I", "--tail", "0.05", "--out", str(out), "--force")
    assert r.returncode == 0, r.stderr
    assert (out / "notes.txt").read_text() == "mine\n"
    assert (out / "summary.json").is_file()


def test_output_folders_that_are_broken_or_looping_links(tmp_path):
    os.symlink(tmp_path / "b", tmp_path / "a")
    os.symlink(tmp_path / "a", tmp_path / "b")
    os.symlink(tmp_path / "nothing", tmp_path / "dangling")
    for out, needle in (
        (tmp_path / "a", "a loop of symbolic links"),
        (tmp_path / "a" / "sub", "a loop of symbolic links"),
        (tmp_path / "dangling", "is a symbolic link to nothing"),
    ):
        assert_one_line_error(run("simulate", "--variant", "I", "--out", str(out)), needle)
    assert not (tmp_path / "nothing").exists()


@pytest.mark.parametrize(
    "limits",
    [
        "joint_speed_rad_per_s = 1e-9",
        "joint_acceleration_rad_per_s2 = 1e-9",
        "joint_speed_rad_per_s = 1e12\njoint_acceleration_rad_per_s2 = 1e12\n"
        "joint_jerk_rad_per_s3 = 1e12",
    ],
    ids=["slow", "sluggish", "huge"],
)
def test_cycle_limits_ruckig_cannot_time_are_one_line(tmp_path, limits):
    f = tmp_path / "t.toml"
    f.write_text(TASK.format(dwell=0.25, limits=f"[limits]\n{limits}"))
    r = run("cycle", "--task", str(f), "--out", str(tmp_path / "o"), "--quiet", timeout=300)
    line = assert_one_line_error(r, "no jerk-limited motion")
    assert len(line) < 600
    assert not (tmp_path / "o").exists()


def test_cycle_point_errors_name_the_task_file(tmp_path):
    f = tmp_path / "t.toml"
    f.write_text(TASK.format(dwell=0.25, limits="").replace("[0.3, 1.2, 1.0]", "[0.6, 0.4, 3.6]"))
    line = assert_one_line_error(
        run("cycle", "--task", str(f), "--out", str(tmp_path / "o")), "fruit 1"
    )
    assert "t.toml" in line


def test_cycle_refusals_name_what_the_task_can_change(tmp_path):
    f = tmp_path / "t.toml"
    f.write_text(TASK.format(dwell=1e9, limits=""))
    r = run("cycle", "--task", str(f), "--out", str(tmp_path / "o"), "--quiet", capped=True)
    line = assert_one_line_error(r, "would need about")
    assert "dwell_s" in line and "--tail" not in line


def test_huge_counts_in_a_refusal_are_short(tmp_path):
    line = assert_one_line_error(
        run("simulate", "--vmax", "1e-300", "--amax", "1", capped=True), "would need about"
    )
    assert len(line) < 400


def test_modes_along_a_path_refuses_more_poses_than_it_can_use():
    line = assert_one_line_error(
        run("modes", "--path", "--variant", "I", "--samples", "100000000", capped=True),
        "100,000,000 poses is too many",
    )
    assert "at most 10,000" in line


@pytest.mark.parametrize(
    ("flags", "needle"),
    [
        (["--damping-coefficient", "1e20"], "damping coefficient = 1e+20 N·m·s/rad is not allowed"),
        (["--payload", "1e50"], "payload = 1e+50 kg is not allowed"),
        (["--vmax", "1e308", "--amax", "1e308", "--engine", "analytic"], "vmax = 1e+308 m/s"),
        (["--amax", "1e200", "--engine", "analytic"], "amax = 1e+200 m/s² is not allowed"),
        (["--stiffness", "1e300"], "stiffness = 1e+300 N·m/rad is not allowed"),
        (
            ["--controller-stiffness-scale", "1e-300", "--compensation", "feedforward"],
            "controller stiffness scale = 1e-300 (a ratio) is not allowed; it must be finite, "
            ">= 0.001",
        ),
    ],
    ids=["damping", "payload", "speed", "acceleration", "stiffness", "controller-scale"],
)
def test_numbers_beyond_what_the_arm_can_mean_name_the_range(flags, needle):
    args = flags if "--vmax" in flags else ["--variant", "III", *flags]
    line = assert_one_line_error(run("simulate", *args, capped=True), needle)
    assert "<=" in line or ">=" in line


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["simulate", "--variant", "I", "--shaper-pose", "start"], "--shaper-pose chooses"),
        (["simulate", "--variant", "I", "--max-steps", "10"], "this simulate runs mujoco"),
        (["sweep", "--vmax", "1", "--amax-ratio", "5", "--max-steps", "10", "--out", "{out}"],
         "this sweep runs mujoco"),
        (["modes", "--path", "--variant", "I", "--compensation", "feedforward"], "--compensation"),
        (["modes", "--path", "--variant", "I", "--tail", "1"], "--tail changes"),
        (["simulate", "--variant", "I", "--compensation", "feedforward+shaped:"], "is unknown"),
    ],
    ids=["shaper-pose", "max-steps", "sweep-max-steps", "modes-compensation", "modes-tail",
         "empty-shaper"],
)  # fmt: skip
def test_flags_a_run_would_ignore_are_refused(tmp_path, args, needle):
    out = str(tmp_path / "o")
    assert_one_line_error(run(*(a.format(out=out) for a in args)), needle)
    assert not (tmp_path / "o").exists()


def test_a_strict_sweep_stops_at_an_arm_that_cannot_rest(tmp_path):
    args = ["sweep", "--vmax", "1", "--amax-ratio", "5", "--stiffness", "100", "25000"]
    r = run(*args, "--out", str(tmp_path / "a"), "--quiet")
    assert r.returncode == 0, r.stderr
    rows = (tmp_path / "a" / "results.csv").read_text().splitlines()
    assert any("warning:" in row for row in rows[1:])
    line = assert_one_line_error(
        run(*args, "--out", str(tmp_path / "b"), "--quiet", "--strict"), "(--strict)"
    )
    assert "case 0" in line
    assert not (tmp_path / "b").exists()


def test_modes_at_a_pose_the_arm_cannot_rest_at_warn_and_skip_the_check():
    r = run("modes", "--pose", "0.3", "1.2", "1.0", "--stiffness", "10")
    assert r.returncode == 0, r.stderr
    assert "agrosim: warning: the arm has no stable rest" in r.stderr
    assert "nan" not in r.stdout and "MuJoCo check skipped" in r.stdout
    assert "Traceback" not in r.stderr and "RuntimeWarning" not in r.stderr


def test_a_scenario_name_is_one_printable_line(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('variant = "III"\nname = "x\\ny"\n')
    assert_one_line_error(run("simulate", "--scenario", str(f)), "must be one line of printable")


def test_a_memory_limit_that_is_not_finite_says_so():
    assert_one_line_error(
        run("simulate", "--variant", "I", AGROSIM_MAX_MEMORY="1e400"), "is not finite"
    )

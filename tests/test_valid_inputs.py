"""Valid inputs simulate, on every engine: any profile the path module builds, tiny and huge
numbers within range, a case that cannot run inside a sweep."""

from __future__ import annotations

import csv
import itertools
import math

import numpy as np
import pytest

from agrosim import engines
from agrosim.choices import PROFILE
from agrosim.control.command import build_command
from agrosim.plan.plan import plant_drive
from agrosim.scenario import Scenario, variant
from agrosim.scenario.path import BREAKPOINT_MERGE_S
from clirun import assert_one_line_error, run

TRIANGLES = [
    ("--variant", "I", "--vmax", "3", "--amax", "5"),  # too short to reach 3 m/s: a triangle
    ("--variant", "I", "--end", "0.5", "0.6", "0.0"),  # a 10 cm path
    ("--variant", "III", "--end", "0.5", "0.5", "0.001", "--profile", "sine"),  # 1 mm, sin² ramps
    ("--vmax", "9.0", "--amax", "45"),  # Table 1's path at 9 m/s: once a CubicSpline crash
]


@pytest.mark.parametrize(
    "args", TRIANGLES, ids=["issue example", "10 cm", "1 mm sine", "9 m/s on Table 1's path"]
)
@pytest.mark.parametrize("engine", engines.names())
def test_triangular_profiles_simulate_on_every_engine(args, engine):
    r = run("simulate", *args, "--tail", "0.05", "--engine", engine)
    assert r.returncode == 0, r.stderr
    assert "max |Δp| during motion" in r.stdout


@pytest.mark.parametrize("kind", PROFILE.values)
def test_every_path_length_gives_clean_pieces_and_a_command_on_each(arm, kind):
    for length in np.geomspace(1e-3, 1.1, 60):
        s = Scenario(
            start_m=(0.5, 0.5, 0.0),
            end_m=(0.5, 0.5 + float(length), 0.0),
            vmax_mps=3.0,
            amax_mps2=5.0,
            profile=kind,
        )
        edges = (0.0, *s.path.profile.breakpoints_s)
        gaps = np.diff(edges)
        assert (gaps > BREAKPOINT_MERGE_S).all(), (length, edges)
        command = build_command(s, arm, "unused.xml", plant_drive(s, arm))
        for lo, hi in itertools.pairwise(edges):
            f = command.interpolant(lo, hi)
            values = np.array([f(float(t)) for t in np.linspace(lo, hi, 5)])
            assert np.isfinite(values).all(), (length, lo, hi)


@pytest.mark.parametrize("engine", engines.names())
def test_a_tail_of_a_microsecond_and_a_run_shorter_than_a_sample(engine):
    for s in (
        variant("III", tail_s=1e-6),
        variant("III", end_m=(0.5, 0.5, 0.001), vmax_mps=10.0, amax_mps2=1e4, tail_s=1e-4),
    ):
        r = engines.get(engine).simulate(s)
        assert np.isfinite(r.p).all() and r.t[-1] <= s.end_time_s


def test_a_render_of_one_frame(tmp_path):
    out = tmp_path / "r"
    r = run("render", "--vmax", "10", "--amax", "1e4", "--start", "0.5", "0.5", "0",
            "--end", "0.5", "0.5", "0.001", "--tail", "0.0001", "--fps", "1", "--width", "32",
            "--height", "32", "--out", str(out), MUJOCO_GL="egl")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "1 frame at 1 fps" in r.stdout
    for name in ("start", "middle", "end"):
        assert (out / f"frame_{name}.png").is_file()


def test_a_case_that_cannot_rest_is_its_rows_failure_unless_strict(tmp_path):
    args = ("sweep", "--vmax", "1", "2", "--amax-ratio", "5", "--payload", "0", "1000",
            "--stiffness", "1000", "--tail", "0.05", "--quiet")  # fmt: skip
    r = run(*args, "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    assert "2 cases failed (cases 1, 3; see the status column)" in r.stderr
    with (tmp_path / "o" / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [row["status"] == "ok" for row in rows] == [True, False, True, False]
    failed = rows[1]
    assert failed["status"].startswith("failed: the drives (k = 1000")
    assert math.isnan(float(failed["max_abs_error_z_m"]))
    assert float(rows[0]["max_abs_error_z_m"]) > 0
    line = assert_one_line_error(run(*args, "--strict", "--out", str(tmp_path / "s")), "(--strict)")
    assert "payload 1000 kg" in line and "--timestep" not in line
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize(
    ("key", "value", "needle"),
    [
        ("payload_kg", '"x"', "payload = 'x' must be a number in kg"),
        ("feedback_gain", '"x"', "feedback gain = 'x' must be a number (a ratio)"),
        ("start_m", "[1, 2]", "start = [1, 2] must be 3 numbers x y z in m"),
        ("tail_s", "true", "tail = True must be a number in s"),
    ],
)
def test_scenario_file_types_name_the_unit(tmp_path, key, value, needle):
    f = tmp_path / "s.toml"
    f.write_text(f'variant = "I"\n{key} = {value}\n')
    assert_one_line_error(run("simulate", "--scenario", str(f)), needle)

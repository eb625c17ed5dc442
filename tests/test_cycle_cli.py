"""``agrosim cycle`` through the command line: the example end to end, its files, bad input."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from agrosim import choices
from agrosim.outputs.cycle_report import CYCLE_COLUMNS, CYCLE_FILES
from agrosim.studies.cycle import engines_agree

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "cycle.toml"


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "agrosim.cli", "cycle", "--quiet", *args],
        capture_output=True,
        text=True,
        check=False,
    )


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    out = tmp_path_factory.mktemp("cycle") / "run"
    r = run("--task", str(EXAMPLE), "--out", str(out))
    assert r.returncode == 0, r.stderr
    return out, r.stdout, json.loads((out / "cycle.json").read_text())


def test_example_prints_both_cycle_times_and_the_ratio(example):
    _, stdout, s = example
    assert len(s["fruits"]) == 5
    pct = 100 * s["shorter_than_baseline"]
    assert f"agrosim's cycle is {pct:.1f} % shorter than the baseline's" in stdout
    assert f"cycle {s['cycle_time_s']:.3f} s" in stdout
    assert f"cycle {s['baseline_cycle_time_s']:.3f} s" in stdout
    assert s["cycle_time_s"] < s["baseline_cycle_time_s"]
    assert "defaults: variant III" in stdout


def test_readme_example_is_what_the_example_prints(example):
    """Every line of the README's example (but the command, the elision and the files line) is
    a line the example prints now: the cycle times, every fruit's timing and errors."""
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"<!-- cycle-example:start -->\n```console\n(.*?)\n```", readme, re.S)
    assert block is not None
    shown = [
        line for line in block.group(1).splitlines() if not line.startswith(("$ ", "…", "wrote "))
    ]
    _, stdout, _ = example
    printed = stdout.splitlines()
    assert len(shown) >= 15
    for line in shown:
        assert line in printed, line


def test_example_writes_its_files_and_every_dwell_holds_on_both_engines(example):
    out, _, s = example
    manifest = ".agrosim-run.json"  # the output folder's manifest
    assert sorted(p.name for p in out.iterdir()) == sorted([manifest, *CYCLE_FILES])
    tol = s["task"]["tolerance_m"]
    for f in s["fruits"]:
        for key in ("move_time_s", "settle_time_s", "max_error_dwell_m"):
            assert key in f and key in f["baseline"]
        for plan in (f, f["baseline"]):
            for key in ("max_error_dwell_m", "max_error_approach_m"):
                e = plan[key]
                assert e["mujoco"] <= tol and e["analytic"] <= tol
                assert engines_agree(e["mujoco"], e["analytic"])
    for name in choices.PLANNERS:
        assert s[name]["tolerance_met"] == {"mujoco": True, "analytic": True}
        assert s[name]["engines_agree"]
    shares = sum(
        f[k]
        for f in s["fruits"]
        for k in ("move_time_s", "settle_time_s", "dwell_s", "return_time_s")
    )
    assert shares == pytest.approx(s["cycle_time_s"], abs=1e-9)


def test_example_timeseries_has_the_phase_of_every_millisecond(example):
    out, _, s = example
    with (out / "timeseries.csv").open() as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == CYCLE_COLUMNS
    t = np.array([float(r[0]) for r in rows[1:]])
    np.testing.assert_allclose(np.diff(t), choices.SAMPLE_PERIOD_S, atol=1e-12)
    assert t[-1] == pytest.approx(s["cycle_time_s"] + choices.CYCLE_TAIL_S, abs=1e-3)
    phases = [r[-1] for r in rows[1:]]
    assert set(phases) == set(choices.CYCLE_PHASES)
    dwell_ms = sum(p == "dwell" for p in phases)
    expected = len(s["fruits"]) * s["task"]["dwell_s"] / choices.SAMPLE_PERIOD_S
    assert abs(dwell_ms - expected) <= len(s["fruits"])  # one sample per window at its edges


def test_example_plot_has_pixels(example):
    out, _, _ = example
    img = np.asarray(Image.open(out / "cycle_errors.png").convert("RGB")).astype(float)
    assert img.shape[0] > 400 and img.std() > 20


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (
            "[task]\nhome_m = [0.6, 0.4, 0.6]\nfruits_m = [[0, 1.2, 1], [3, 0, 1]]\n"
            "dwell_s = 0.2\ntolerance_m = 0.002\n",
            "fruit 2: point (3, 0, 1) m is 3 m from the shoulder (0, 0, 1); reachable distances",
        ),
        (
            "[task]\nhome_m = [0.6, 0.4, 0.6]\nfruits_m = [[0, 1.2, 1]]\ndwell_s = -1\n"
            "tolerance_m = 0.002\n",
            "dwell_s = -1 s is not allowed; it must be finite and > 0",
        ),
    ],
)
def test_bad_task_is_one_line_exit_2_and_nothing_written(tmp_path, text, needle):
    f = tmp_path / "t.toml"
    f.write_text(text)
    out = tmp_path / "out"
    r = run("--task", str(f), "--out", str(out))
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("agrosim: error: ")
    assert needle in r.stderr
    assert not out.exists()


def test_render_flags_without_render_are_refused(tmp_path):
    r = run("--task", str(EXAMPLE), "--out", str(tmp_path / "o"), "--fps", "10")
    assert r.returncode == 2 and "--fps applies to --render" in r.stderr


def test_one_fruit_cycle_renders(tmp_path):
    f = tmp_path / "t.toml"
    f.write_text(
        "[task]\nhome_m = [0.6, 0.4, 0.6]\nfruits_m = [[0.3, 1.2, 1.1]]\ndwell_s = 0.2\n"
        "tolerance_m = 0.002\n"
    )
    out = tmp_path / "r"
    r = run(
        "--task",
        str(f),
        "--out",
        str(out),
        "--render",
        "--width",
        "160",
        "--height",
        "96",
        "--fps",
        "10",
    )
    assert r.returncode == 0, r.stderr
    names = {p.name for p in out.iterdir()}
    assert {"render.mp4", "render.gif", "frame_start.png", "frame_end.png"} <= names
    start, middle = (
        np.asarray(Image.open(out / f"frame_{k}.png").convert("RGB")).astype(float)
        for k in ("start", "middle")
    )
    assert start.shape == (96, 160, 3) and start.std() > 10  # a picture, not a flat colour
    moved = np.abs(start - middle).max(axis=-1) > 40  # pixels the arm left or reached
    assert moved.mean() > 0.005
    assert re.search(r"render\.mp4", r.stdout)

"""Limits: every engine's memory estimate bounds what it allocates, and runs above the limit are
refused before anything is allocated — tried through the command line with a capped address
space, so that a run that did allocate would fail differently."""

from __future__ import annotations

import shutil
import tracemalloc
from dataclasses import replace

import numpy as np
import pytest

from agrosim import choices, engines
from agrosim.control import command
from agrosim.errors import LimitError, ScenarioError
from agrosim.plan import build_plan
from agrosim.scenario import budget, variant
from clirun import assert_one_line_error, run

SLACK = 4.0
"""An estimate may exceed the measured peak by at most this factor (it must never be below)."""


@pytest.mark.parametrize(
    ("text", "value"),
    [("100000", 100000), ("2G", 2e9), ("512M", 512e6), ("1.5GiB", 1.5 * 2**30), ("8gb", 8e9)],
)
def test_sizes_are_read_as_written(text, value):
    assert budget.parse_size(text) == int(value)


def test_sizes_are_printed_so_that_they_read_back():
    for n in (1, 1234, 5 * 2**20, 3.3 * 2**30, 2**41):
        again = budget.parse_size(budget.format_bytes(n).replace(" ", ""))
        assert abs(again - n) <= 0.01 * n + 1


@pytest.mark.parametrize("text", ["", "lots", "-1G", "0", "1X"])
def test_bad_sizes_are_refused(text):
    with pytest.raises(ScenarioError):
        budget.parse_size(text)


def test_limits_nest_and_the_environment_is_the_default(monkeypatch):
    assert budget.current().memory_bytes == choices.MAX_MEMORY_BYTES
    monkeypatch.setenv(choices.MAX_MEMORY_ENV, "1G")
    assert budget.current().memory_bytes == 10**9
    with budget.limits(memory_bytes=5):
        assert budget.current().memory_bytes == 5
        with pytest.raises(LimitError, match="would need about 1 KiB of memory"):
            budget.check_memory(1024, "this")
    assert budget.current().memory_bytes == 10**9


def _peak(f) -> int:
    command.clear_cache()
    tracemalloc.start()
    try:
        f()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


LONG = variant("I", tail_s=20.0)
MIXED = [variant("I", tail_s=12.0), variant("III", tail_s=5.0), variant("II", tail_s=18.0)]


@pytest.fixture(scope="module")
def preset():
    from agrosim.studies.drives import preset

    return preset()


@pytest.mark.parametrize("drive", ["paper", "two-inertia"])
@pytest.mark.parametrize("name", ["mujoco", "analytic-rk4"])
def test_fixed_step_estimates_bound_what_is_allocated(name, drive, preset):
    e = engines.get(name)
    kw = {} if drive == "paper" else {"drive": preset}
    single = build_plan(replace(LONG, **kw))
    batch = [build_plan(replace(s, **kw)) for s in MIXED]
    e.simulate(build_plan(variant("I", tail_s=0.01, **kw)))  # imports, compiled models
    for plans, record in (([single], True), (batch, False)):
        dt = e.step_for(plans[0]).timestep_s  # type: ignore[attr-defined]
        need, nstep, _ = e.memory_bytes(plans, dt, record)  # type: ignore[attr-defined]
        if record:
            peak = _peak(lambda: e.simulate(single))
        else:
            peak = _peak(lambda: e.simulate_batch(batch))
        assert nstep > 30_000  # long enough that the per-step terms dominate
        assert peak <= need <= SLACK * peak, (name, drive, record, peak, need)


@pytest.mark.parametrize("drive", ["paper", "two-inertia"])
def test_adaptive_estimate_bounds_what_is_allocated(drive, preset):
    e = engines.get("analytic")
    kw = {} if drive == "paper" else {"drive": preset}
    plan = build_plan(variant("III", tail_s=3.0, **kw))
    e.simulate(build_plan(variant("I", tail_s=0.01, **kw)))  # imports
    need = e.memory_bytes(plan)  # type: ignore[attr-defined]
    peak = _peak(lambda: e.simulate(plan))
    assert peak <= need <= SLACK * peak, (peak, need)


def test_adaptive_steps_prediction_is_at_most_what_dop853_takes():
    e = engines.get("analytic")
    for s in (variant("III"), variant("I", stiffness_nm_per_rad=1e6, tail_s=0.2)):
        plan = build_plan(s)
        taken = e.simulate(plan).settings["rhs_evaluations"] / 12  # DOP853: 12 stages a step
        assert e.predicted_steps(plan) <= taken  # type: ignore[attr-defined]


def test_feedforward_filter_estimate_bounds_what_building_the_command_allocates():
    s = variant("III", damper="relative", compensation="feedforward", tail_s=20.0)
    # Imports; another reference, so that none of the command's cached parts is reused.
    build_plan(variant("II", damper="relative", compensation="feedforward", tail_s=0.01))
    peak = _peak(lambda: build_plan(s))
    need = command.command_bytes(s)
    assert peak <= need <= SLACK * peak, (peak, need)


@pytest.mark.parametrize("vmax", [3.71, 0.2])
def test_two_inertia_feedforward_estimate_bounds_what_building_its_command_allocates(vmax, preset):
    """The exact inversion: its jets at the forcing nodes and at every cell's Chebyshev points."""
    kw = {"drive": preset, "profile": "smooth-jerk", "compensation": "feedforward"}
    build_plan(variant("II", **kw))  # imports; another reference, so nothing cached is reused
    s = variant("III", vmax_mps=vmax, amax_mps2=5 * vmax, tail_s=0.01, **kw)

    def build() -> None:
        build_plan(s).command.values(np.array([0.5 * s.duration_s]))  # the cells are built

    peak = _peak(build)
    need = command.command_bytes(s)
    assert s.duration_s > 6 if vmax < 1 else True
    assert peak <= need <= SLACK * peak, (peak, need)


def test_a_sweep_keeps_less_than_its_estimate_per_case():
    from agrosim.studies.sweep import CASE_BYTES, SweepGrid, run_sweep

    grid = SweepGrid(
        vmax_mps=tuple(1 + 0.01 * i for i in range(60)),
        amax_ratio=5.0,
        stiffness_nm_per_rad=(2e4, 3e4),
        engine="analytic-rk4",
        tail_s=0.01,
    )
    run_sweep(SweepGrid(vmax_mps=(1.0,), amax_ratio=5.0, engine="analytic-rk4", tail_s=0.01))
    command.clear_cache()
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    rows = run_sweep(grid)
    command.clear_cache()  # the command cache is bounded on its own (below)
    kept = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    assert 0 < kept / len(rows) <= CASE_BYTES, kept / len(rows)


def test_the_command_cache_is_bounded_in_bytes(monkeypatch):
    monkeypatch.setattr(command, "CACHE_BYTES", 2 * 1024**2)
    command.clear_cache()
    one = 0
    for v in (1.0, 1.1, 1.2, 1.3, 1.4, 1.5):
        table = build_plan(variant("I", vmax_mps=v, tail_s=2.0)).command.step_table(2.5e-4, 20_000)
        arrays = (table.times, table.values, table.step, table.starts, table.lengths)
        one = max(one, sum(a.nbytes for a in arrays))
    assert len(command._TABLES) >= 1 and command.cached_bytes() <= 2 * 1024**2 + one
    assert command.cached_bytes() < 6 * one  # older tables were let go
    command.clear_cache()


# --- Through the command line: refused in one line, before allocating -------------------------


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["simulate", "--variant", "III", "--tail", "1e5"], "MuJoCo on 1 case (400,002,401 steps"),
        (["simulate", "--variant", "III", "--vmax", "1e-5"], "make the run shorter"),
        (["simulate", "--variant", "I", "--amax", "1e-7"], "would need about"),
        (["simulate", "--variant", "III", "--timestep", "1e-9"], "a larger --timestep"),
        (["simulate", "--variant", "III", "--engine", "analytic-rk4", "--tail", "1e5"],
         "the RK4 engine on 1 case"),
        (["simulate", "--variant", "III", "--engine", "analytic", "--tail", "1e5"],
         "adaptive steps, above the limit of 100,000"),
        (["simulate", "--variant", "III", "--engine", "analytic", "--stiffness", "1e12"],
         "use --engine analytic-rk4 or mujoco"),
        (["simulate", "--variant", "III", "--compensation", "feedforward", "--damper",
          "relative", "--vmax", "1e-4", "--amax", "5e-4"], "the drive command of III would need"),
        (["simulate", "--variant", "III", "--compensation", "feedforward", "--drive",
          "servo_harmonic", "--profile", "smooth-jerk", "--vmax", "1e-3", "--amax", "5e-3"],
         "the drive command of III would need"),
        (["simulate", "--variant", "III", "--drive", "servo_harmonic", "--tail", "1e5"],
         "MuJoCo on 1 case"),
        (["simulate", "--variant", "I", "--tail", "50", "--max-memory", "10M"],
         "above the limit of 9.54 MiB"),
        (["sweep", "--vmax", "1", "2", "--amax-ratio", "5", "--tail", "1e4", "--out", "x"],
         "use a smaller --chunk-size"),
        (["sweep", "--vmax", *[str(1 + i / 1000) for i in range(1000)], "--stiffness",
          *[str(1e4 + i) for i in range(1000)], "--amax-ratio", "5", "--out", "x"],
         "a sweep of 1,000,000 cases"),
        (["sweep", "--vmax", "1", "--amax-ratio", "5", "--engine", "analytic", "--tail", "1e4",
          "--out", "x"], "case 0 (vmax_mps = 1) on the adaptive analytic engine"),
        (["render", "--variant", "I", "--tail", "2e4", "--fps", "60", "--out", "x"],
         "a render of 1200253 frames at 960×540"),
    ],
)  # fmt: skip
def test_runs_above_the_limit_are_refused_before_allocating(tmp_path, args, needle):
    r = run(*[str(tmp_path / "o") if a == "x" else a for a in args], capped=True)
    assert_one_line_error(r, needle)
    assert "--max-memory" in r.stderr or "--max-steps" in r.stderr
    assert not (tmp_path / "o").exists()


def test_the_environment_and_the_flag_raise_the_limit(tmp_path):
    args = ("simulate", "--variant", "I", "--tail", "5")
    assert_one_line_error(run(*args, AGROSIM_MAX_MEMORY="10M"), "above the limit of 9.54 MiB")
    assert run(*args, "--max-memory", "1G", AGROSIM_MAX_MEMORY="10M").returncode == 0
    assert run(*args, AGROSIM_MAX_MEMORY="1G").returncode == 0


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="needs Debian's xvfb")
def test_the_viewer_is_refused_before_allocating():
    import subprocess
    import sys

    from clirun import env

    r = subprocess.run(
        ["xvfb-run", "-a", sys.executable, "-m", "agrosim", "view", "--variant", "I",
         "--tail", "1e5", "--seconds", "1"],
        capture_output=True, text=True, env=env(), timeout=120, check=False,
    )  # fmt: skip
    assert_one_line_error(r, "the viewer's controls (")


def test_reproduce_refused_in_either_process_names_a_limit_that_would_do(tmp_path):
    """Each of reproduce's two processes has half the limit: the advice is for the whole one."""
    from agrosim.scenario.budget import parse_size

    r = run("reproduce", "--quiet", "--max-memory", "300M", "--out", str(tmp_path / "o"))
    assert_one_line_error(r, "above 50% of the limit of 286 MiB (the study runs in two processes")
    suggested = r.stderr.rsplit("--max-memory ", 1)[1].split(")")[0]
    assert parse_size(suggested) > 2 * 0.5 * 300e6, r.stderr
    ok = run("reproduce", "--quiet", "--max-memory", suggested, "--out", str(tmp_path / "o"))
    assert ok.returncode == 0, ok.stderr


def test_reproduce_advice_names_only_what_reproduce_has(tmp_path):
    """reproduce has no --timestep, --tail, --vmax or --amax: its refusals do not suggest them."""
    from pathlib import Path

    import agrosim

    preset = Path(agrosim.__file__).parent / "model" / "data" / "drives" / "servo_harmonic.toml"
    drive = tmp_path / "light_rotor.toml"  # its fastest mode needs a step below the study's
    drive.write_text(
        preset.read_text().replace("[6.1, 6.1, 4.4]", "[0.3, 0.3, 0.3]", 1), encoding="utf-8"
    )
    r = run("reproduce", "--quiet", "--drive", str(drive), "--out", str(tmp_path / "o"))
    assert_one_line_error(r, "reproduce runs its studies at fixed steps; change the drive file")
    assert "--timestep" not in r.stderr.split("; ", 1)[1].split("reproduce runs", 1)[1]
    r = run("reproduce", "--quiet", "--max-memory", "300M", "--out", str(tmp_path / "o"))
    assert "two processes, each with its share); raise --max-memory (e.g." in r.stderr, r.stderr
    assert "--tail" not in r.stderr and "--vmax" not in r.stderr

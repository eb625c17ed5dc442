"""Sweeps: the grid, both engines agreeing, the CLI's files, and a real Dask cluster."""

from __future__ import annotations

import csv
from dataclasses import replace

import numpy as np
import pytest

from agrosim.cli import main
from agrosim.errors import ScenarioError
from agrosim.studies.sweep import COLUMNS, SweepGrid, load_grid, run_sweep

GRID = SweepGrid(
    vmax_mps=(0.5, 2.0, 3.71),
    amax_ratio=5.0,
    stiffness_nm_per_rad=(15000.0, None),
    damper=("absolute", "relative"),
    payload_kg=(0.0, 1.0),
    tail_s=0.2,
)
REL = 1e-4  # the sweep requirement: batched analytic engine vs MuJoCo on the max errors


@pytest.fixture(scope="module")
def rows_mujoco():
    return run_sweep(GRID)


def test_grid_is_the_cartesian_product():
    cases = GRID.cases()
    assert len(cases) == 3 * 2 * 2 * 2
    assert {s.amax_mps2 for s in cases} == {2.5, 10.0, 18.55}
    assert {s.payload_kg for s in cases} == {0.0, 1.0}
    assert GRID.swept == ["vmax_mps", "stiffness_nm_per_rad", "damper", "payload_kg"]


def test_batched_analytic_engine_agrees_with_mujoco(rows_mujoco):
    rows_an = run_sweep(replace(GRID, engine="analytic-rk4"))
    for m, a in zip(rows_mujoco, rows_an, strict=True):
        assert m["case"] == a["case"]
        for key in ("max_abs_error", "max_abs_error_all"):
            mj = np.array([m[f"{key}_{x}_m"] for x in "xyz"])
            an = np.array([a[f"{key}_{x}_m"] for x in "xyz"])
            assert np.abs(mj - an).max() <= REL * mj.max()


def test_dask_cluster_gives_identical_results(rows_mujoco):
    from dask.distributed import LocalCluster

    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        rows = run_sweep(GRID, chunk_size=5, scheduler=cluster.scheduler_address)
    assert rows == rows_mujoco  # bit-identical, in grid order


def test_sweep_cli_writes_results_and_plots(tmp_path, capsys):
    out = tmp_path / "sw"
    assert (
        main(
            [
                "sweep",
                "--vmax",
                "0.3712",
                "1.855",
                "3.71",
                "--amax-ratio",
                "5",
                "--damper",
                "absolute",
                "--stiffness",
                "20000",
                "30000",
                "--engine",
                "mujoco",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    assert sorted(p.name for p in out.iterdir()) == [
        ".agrosim-run.json",
        "errors_vs_speed.png",
        "heatmap.png",
        "results.csv",
    ]
    with (out / "results.csv").open() as f:
        table = list(csv.DictReader(f))
    assert len(table) == 6 and list(table[0]) == COLUMNS
    assert "6 cases on mujoco" in capsys.readouterr().out


def test_grid_file(tmp_path):
    f = tmp_path / "g.toml"
    f.write_text(
        'vmax_mps = [1.0, 2.0]\namax_ratio = 5.0\ndamper = "relative"\n'
        'start_m = [0.5, 0.5, 0.0]\nengine = "analytic-rk4"\n'
    )
    g = load_grid(f)
    assert g.vmax_mps == (1.0, 2.0) and g.damper == ("relative",) and g.engine == "analytic-rk4"
    assert g.start_m == ((0.5, 0.5, 0.0),)
    f.write_text("vmax_mps = [1.0]\nspeed = 3\n")
    with pytest.raises(ScenarioError, match="unknown key"):
        load_grid(f)


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"vmax_mps": (1.0,)}, "amax"),
        ({"vmax_mps": (1.0,), "amax_ratio": -1.0}, "ratio"),
        ({"vmax_mps": (-1.0,), "amax_ratio": 5.0}, "vmax = -1.0"),
        ({"vmax_mps": (1.0,), "amax_ratio": 5.0, "payload_kg": (-2.0,)}, "payload = -2.0"),
        ({"vmax_mps": (1.0,), "amax_ratio": 5.0, "engine": "gpu"}, "engine = 'gpu'"),
    ],
)
def test_bad_grids(kwargs, needle):
    with pytest.raises(ScenarioError, match=needle):
        SweepGrid(**kwargs).cases()


def test_grid_file_names_a_drive(tmp_path):
    from agrosim.physics.two_inertia import TwoInertiaDrive

    f = tmp_path / "g.toml"
    f.write_text(
        'vmax_mps = [3.0]\namax_ratio = 5.0\ndrive = "servo_harmonic"\nprofile = "scurve"\n'
    )
    g = load_grid(f)
    assert isinstance(g.drive, TwoInertiaDrive)
    assert all(s.drive == g.drive and s.profile == "scurve" for s in g.cases())


def test_a_command_does_not_depend_on_what_the_process_has_loaded():
    """Dask workers, the second process of ``reproduce`` and this one agree to the bit only if
    no number depends on which modules happen to be loaded (numba's sin differs from numpy's in
    the last bit): the same plan's command, with and without the compiled kernels imported."""
    import subprocess
    import sys

    from clirun import env

    code = (
        "import hashlib, sys\n"
        "if sys.argv[1] == 'numba':\n    import agrosim.engines.rk4\n"
        "from agrosim import build_plan, variant\n"
        "c = build_plan(variant('I', compensation='feedforward')).command\n"
        "print(hashlib.sha256(c.held(5e-4, 9000, 'midpoint').tobytes()).hexdigest())\n"
    )

    def digest(mode: str) -> str:
        args = [sys.executable, "-c", code, mode]
        return subprocess.run(args, capture_output=True, text=True, env=env(), check=True).stdout

    out = {mode: digest(mode) for mode in ("numpy", "numba")}
    assert out["numpy"] == out["numba"] != ""

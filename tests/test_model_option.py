"""``--model`` is honoured by every command: the numbers and pictures are the given arm's."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from agrosim.model import model_path
from agrosim.plan import build_plan
from agrosim.scenario import variant
from clirun import run


@pytest.fixture(scope="module")
def stiff(tmp_path_factory):
    """The arm with twice the paper's drive stiffness (k = 50 000 N·m/rad) and l3 = 0.9 m."""
    text = model_path().read_text().replace('<position kp="25000"/>', '<position kp="50000"/>')
    text = text.replace('<site name="P" pos="1 0 0"', '<site name="P" pos="0.9 0 0"')
    f = tmp_path_factory.mktemp("model") / "stiff.xml"
    f.write_text(text)
    return f


def _maxima(stdout: str) -> list[float]:
    line = next(x for x in stdout.splitlines() if x.startswith("max |Δp| during motion"))
    return [float(v) for v in line.split()[-3:]]


def test_reproduce_reports_the_given_arm(stiff, tmp_path):
    r = run("--model", str(stiff), "reproduce", "--quiet", "--out", str(tmp_path / "rep"))
    assert r.returncode == 0, r.stderr
    headline = json.loads((tmp_path / "rep" / "summary.json").read_text())["headline"]
    for row in headline:
        sim = run("--model", str(stiff), "simulate", "--variant", row["variant"])
        default = run("simulate", "--variant", row["variant"])
        mine = np.array(_maxima(sim.stdout))
        np.testing.assert_allclose(1e3 * np.array(row["mujoco_m"]), mine, atol=6e-5)  # 4 decimals
        assert np.abs(mine - np.array(_maxima(default.stdout))).max() > 0.1  # another arm


def test_renders_and_the_viewer_draw_the_given_arm(stiff):
    from agrosim.outputs.render import scene_model

    plan = build_plan(variant("III"), stiff)
    scene = scene_model(plan)  # what render and view draw
    site = mujoco.mj_name2id(scene, mujoco.mjtObj.mjOBJ_SITE, "P")
    assert scene.site_pos[site][0] == pytest.approx(0.9)


def test_sweep_and_validate_use_the_given_arm(stiff, tmp_path):
    args = ("sweep", "--vmax", "1", "--amax-ratio", "5", "--tail", "0.05", "--quiet")
    mine = run("--model", str(stiff), *args, "--out", str(tmp_path / "a"))
    default = run(*args, "--out", str(tmp_path / "b"))
    assert mine.returncode == default.returncode == 0, mine.stderr
    assert (tmp_path / "a" / "results.csv").read_text() != (
        tmp_path / "b" / "results.csv"
    ).read_text()
    v = run("validate", "--model", str(stiff), "--out", str(tmp_path / "v"))
    assert v.returncode == 0, v.stderr
    report = json.loads((tmp_path / "v" / "pinocchio_check.json").read_text())
    assert report["model_file"].endswith("stiff.xml")

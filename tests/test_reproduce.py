"""``agrosim reproduce``: the report, its honesty checks, and the README's headline numbers."""

from __future__ import annotations

import itertools
import json
import re
from pathlib import Path

import pytest

from agrosim.cli import main
from agrosim.outputs.document import Report
from agrosim.outputs.reproduction_report import default_scenario_matches

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "results"
    assert main(["reproduce", "--out", str(out), "--quiet"]) == 0
    return out, json.loads((out / "summary.json").read_text())


def test_report_files(study):
    out, summary = study
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        ".agrosim-run.json",
        "fig2_variant_I.png",
        "fig3_variant_II.png",
        "fig4_variant_III.png",
        "fit_valley.png",
        "frontier.png",
        "frontier_model_error.png",
        "frontier_real_drive.png",
        "limit_gap.png",
        "report.html",
        "report.md",
        "shaping_robustness.png",
        "summary.json",
    ]
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 9  # self-contained: every figure embedded
    assert 'src="http' not in html and "<link" not in html
    md = (out / "report.md").read_text()
    for needle in (
        "Speed–accuracy frontier",
        "Beyond the paper",
        "Published maxima",
        "claims, one by one",
        "Open modelling choices",
        "Errata",
        "Settings",
        "Hypothesis",
        "What each open choice changes",
        "The ring after braking, measured",
        "input shaping",
        "Shaping against a wrong model",
        "Shaping on top of the feedforward",
        "Real drives",
        "The paper's drive is the real drive's limit",
        "Physics and numerics",
    ):
        assert needle in md
    assert summary["elapsed_s"] < 60


def test_every_claim_is_judged_from_its_numbers(study):
    _, summary = study
    claims = summary["claims"]
    assert len(claims) == 5
    for c in claims:
        assert re.search(r"\d", c["evidence"])
    # The first two verdicts follow from the headline maxima alone.
    maxima = [row["mujoco_m"] for row in summary["headline"]]
    largest_z = all(max(range(3), key=m.__getitem__) == 2 for m in maxima)
    assert claims[0]["verdict"] == ("holds" if largest_z else "does not hold")
    dz = [m[2] for m in maxima]
    assert claims[1]["verdict"] == ("holds" if dz[0] < dz[1] < dz[2] else "does not hold")
    # The static-deflection verdict names exactly the variants whose share is at least half.
    shares = dict(re.findall(r"(I{1,3}): [\d.]+ / [\d.]+ mm = (\d+) %", claims[2]["evidence"]))
    assert set(shares) == {"I", "II", "III"}
    held = [v for v in ("I", "II", "III") if int(shares[v]) >= 50]
    expected = (
        "holds"
        if len(held) == 3
        else "does not hold"
        if not held
        else f"holds for {' and '.join(held)} only"
    )
    assert claims[2]["verdict"] == expected


def test_factorial_verdict_and_hypothesis_fit(study):
    _, summary = study
    assert summary["any_within_tolerance"] is False
    assert max(abs(x) for x in summary["fit"]["rel_diff"]) < 0.05


def test_defaults_follow_the_study(study):
    _, summary = study
    best = summary["best_choice"]
    assert default_scenario_matches({k: best[k] for k in ("damper", "profile")})


def test_readme_blocks_are_what_reproduce_prints(study):
    """Every generated README block is exactly what its renderer makes of a fresh summary."""
    from agrosim.outputs.readme import block_pattern, readme_blocks, render_readme

    _, summary = study
    readme = (ROOT / "README.md").read_text()
    blocks = readme_blocks(summary)
    assert {"headline", "remedies", "findings", "choices", "remedies-text", "audit"} <= set(blocks)
    for name, body in blocks.items():
        found = block_pattern(name).search(readme)
        assert found is not None, f"README has no {name} block"
        assert found.group(1) == body, f"README block {name} is stale: run agrosim.outputs.readme"
    assert render_readme(readme, summary) == readme


def test_frontier_with_model_error(study):
    _, summary = study
    assert summary["frontier_with_model_error_mps"]["feedforward@1mm"] == pytest.approx(
        0.742, rel=0.01
    )


def test_summary_carries_the_joint_speed_threshold_and_the_valley(study):
    from agrosim.choices import FIT_MISFIT_LEVELS
    from agrosim.model import load_parameters
    from agrosim.scenario import Scenario
    from agrosim.scenario.checks import joint_speed_threshold

    _, summary = study
    th = joint_speed_threshold(load_parameters(), Scenario())
    assert th is not None
    assert summary["joint_speed_limit_vmax_mps"] == th.above_mps
    assert summary["joint_speed_threshold"]["below_mps"] == th.below_mps
    valley = summary["fit_valley"]
    fit = summary["fit"]["choice"]
    assert valley["fit_lag_s"] == pytest.approx(
        fit["damping_nms_per_rad"] / fit["stiffness_nm_per_rad"], rel=1e-12
    )
    levels = [r["misfit"] for r in valley["regions"]]
    assert levels == list(FIT_MISFIT_LEVELS)
    for r in valley["regions"]:
        lo, hi = r["lag_s"]
        assert lo < valley["fit_lag_s"] < hi
        lo, hi = r["stiffness_nm_per_rad"]
        assert lo < valley["fit_stiffness_nm_per_rad"] < hi


def test_factorial_at_the_defaults_agrees_with_the_adaptive_engine(study):
    """The factorial's batched RK4 maxima against the headline's adaptive (DOP853) runs."""
    _, summary = study
    effect = summary["choice_effects"][0]
    for row in summary["headline"]:
        batched = [effect["default_maxima_m"][row["variant"]][q] for q in "xyz"]
        assert batched == pytest.approx(row["analytic_m"], rel=1e-5)


def test_ringing_is_fitted_and_stored_with_its_damping_ratio(study, arm):
    # summary.json: the dominant mode of variant III's ring after braking (a damped-sine fit of
    # the MuJoCo run) with its damping ratio, and the second mode; each within 1 % of the
    # linearised end pose's (the requirement; measured ~1e-4).
    import numpy as np

    from agrosim.physics.kinematics import inverse
    from agrosim.physics.modes import paper_drive_modes
    from agrosim.scenario import variant

    _, summary = study
    lin = paper_drive_modes(arm, inverse(arm, np.array(variant("III").end_m)))
    assert summary["ringing_hz"] == pytest.approx(lin[0].f_d_hz, rel=0.01)
    assert summary["ringing_damping_ratio"] == pytest.approx(lin[0].zeta, rel=0.01)
    assert summary["ringing_second_hz"] == pytest.approx(lin[1].f_d_hz, rel=0.01)
    assert summary["ringing_second_damping_ratio"] == pytest.approx(lin[1].zeta, rel=0.01)
    assert len(summary["ringing_modes"]) == 3
    claim = summary["claims"][4]["evidence"]
    assert (
        f"rings at {summary['ringing_hz']:.3f} Hz with ζ = {summary['ringing_damping_ratio']:.3f}"
        in claim
    )


def test_shaping_summary(study):
    _, summary = study
    sh = summary["shaping"]
    labels = [r["label"] for r in sh["nominal"]]
    assert labels[0] == "none" and len(labels) == 6
    assert set(sh["robustness"]) == {"zv", "zvd", "ei", "zv2", "zvd2", "feedforward"}
    assert (
        sh["controller_frequency_errors"][0] == -0.3
        and sh["controller_frequency_errors"][-1] == 0.3
    )
    assert sh["combination"][0]["label"] == "feedforward"


def test_readme_shaping_table_is_what_reproduce_prints(study):
    from agrosim.outputs.shaping_report import shaping_table

    _, summary = study
    rep = Report("")
    rep.table(*shaping_table(summary))
    table = "\n".join(rep.markdown().splitlines()[2:]).strip()
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"<!-- shaping:start -->\n(.*?)\n<!-- shaping:end -->", readme, re.S)
    assert block is not None and block.group(1).strip() == table


def test_readme_real_drive_block_is_what_reproduce_prints(study):
    from agrosim.outputs.drive_report import readme_block

    _, summary = study
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"<!-- real-drive:start -->\n(.*?)\n<!-- real-drive:end -->", readme, re.S)
    assert block is not None and block.group(1).strip() == readme_block(summary).strip()


def test_the_real_drive_frontier_is_finite_and_says_why(study):
    _, summary = study
    real = summary["real_drive"]
    assert set(real["frontier_reasons"].values()) <= {"error", "torque", "speed", "search range"}
    for comp in ("feedforward", "feedback"):
        for tol in ("1mm", "2mm", "5mm"):
            v = real["frontier_mps"][f"{comp}@{tol}"]
            assert v is not None and v < 12, (comp, tol, v)  # no "> 12 m/s" left
            assert summary["frontier_reasons"][f"{comp}@{tol}"] == "search range"
    # the paper's drive is the limit: the gap shrinks with K_p in both readings
    for reading in ("absolute", "relative"):
        gaps = [r["gap_m"] for r in real["limit"] if r["reading"] == reading]
        assert all(a > b for a, b in itertools.pairwise(gaps))
    assert real["numerics"]["real_drive"]["max_m"] < 1e-6
    assert real["numerics"]["paper_drive"]["max_m"] < 1e-6


def test_the_parts_run_beside_the_rest_give_what_they_give_in_one_process(study):
    """``reproduce`` runs input shaping and the real drive in a second process; here, in this."""
    from agrosim.studies import drives as real
    from agrosim.studies.reproduction import beside_parts, real_drive_study

    _, summary = study
    shaping, _, _ = beside_parts(None, None)
    real_part = real_drive_study(real.preset(), None)

    def same(d: object) -> object:
        text = json.dumps(d, default=float)
        return _drop_times(json.loads(text))

    assert same(shaping.summary()) == same(summary["shaping"])
    assert same(real_part.summary()) == same(summary["real_drive"])


def _drop_times(d: object) -> object:
    if isinstance(d, dict):
        return {k: _drop_times(v) for k, v in d.items() if k != "elapsed_s"}
    if isinstance(d, list):
        return [_drop_times(v) for v in d]
    return d

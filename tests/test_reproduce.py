"""``agrosim reproduce``: the report, its honesty checks, and the README's headline numbers."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from agrosim.cli import main
from agrosim.outputs.document import Report
from agrosim.outputs.reproduction_report import default_scenario_matches, headline_table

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
        "frontier.png",
        "frontier_model_error.png",
        "report.html",
        "report.md",
        "summary.json",
    ]
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 5  # self-contained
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


def test_readme_headline_is_what_reproduce_prints(study):
    _, summary = study
    rep = Report("")
    rep.table(*headline_table(summary["headline"]))
    table = "\n".join(rep.markdown().splitlines()[2:]).strip()
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"<!-- headline:start -->\n(.*?)\n<!-- headline:end -->", readme, re.S)
    assert block is not None and block.group(1).strip() == table


def test_readme_remedies_table_is_what_reproduce_prints(study):
    from agrosim.outputs.reproduction_report import remedies_table

    _, summary = study
    rep = Report("")
    rep.table(*remedies_table(summary))
    table = "\n".join(rep.markdown().splitlines()[2:]).strip()
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"<!-- remedies:start -->\n(.*?)\n<!-- remedies:end -->", readme, re.S)
    assert block is not None and block.group(1).strip() == table
    assert summary["frontier_with_model_error_mps"]["feedforward@1mm"] == pytest.approx(
        0.742, rel=0.01
    )

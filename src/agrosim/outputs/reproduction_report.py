"""The reproduction's report: ``report.md``, a self-contained ``report.html``, figures, summary.

Every number in the text comes from the :class:`~agrosim.studies.reproduction.Reproduction` it
is written from, from :mod:`agrosim.choices` or from the model file: none is typed into prose.
"""

from __future__ import annotations

import platform
from pathlib import Path
from typing import Any

import numpy as np

from agrosim import choices
from agrosim.choices import (
    COMPENSATION,
    FRONTIER_MODEL_ERROR,
    PAPER_MAX_DZ_M,
    REPRODUCTION_TOLERANCE,
    TOLERANCES_M,
)
from agrosim.outputs import findings
from agrosim.outputs.document import Report
from agrosim.outputs.drive_report import frontier_cell, real_drive_section
from agrosim.outputs.files import staged_output, write_json
from agrosim.outputs.plots import (
    plot_errors,
    plot_frontier,
    plot_limit,
    plot_shaping_robustness,
    plot_valley,
)
from agrosim.outputs.shaping_report import ROBUSTNESS_FIGURE, ring_section, shaping_section
from agrosim.scenario import FIGURE_OF_VARIANT, TABLE1_VARIANTS, Scenario
from agrosim.studies.factorial import SCENARIO_FACTORS
from agrosim.studies.reproduction import Reproduction

FIGURES = {v: f"fig{FIGURE_OF_VARIANT[v]}_variant_{v}.png" for v in TABLE1_VARIANTS}
"""File name of each variant's error plot."""
VALLEY_FIGURE = "fit_valley.png"
"""File name of the fit's misfit over k and c/k."""


def _mm(x: float) -> str:
    return f"{1e3 * x:.3f}"


def _pct(x: float) -> str:
    return f"{100 * x:+.1f} %"


def _limit(v: float | None, reason: str) -> str:
    return frontier_cell(v, reason, choices.FRONTIER_SEARCH_VMAX_MPS)


def write_reproduction(out: str | Path, study: Reproduction) -> dict[str, Any]:
    """Write the report, its figures and ``summary.json`` into ``out``; returns the summary."""
    summary = study.summary()
    with staged_output(out) as tmp:
        for v in TABLE1_VARIANTS:
            plot_errors([study.runs_mujoco[v], study.runs_analytic[v]], tmp / FIGURES[v])
        plot_frontier(study.frontier, tmp / "frontier.png")
        plot_frontier(study.frontier_model_error, tmp / "frontier_model_error.png")
        plot_frontier(study.real_drive.frontier, tmp / "frontier_real_drive.png")
        plot_limit(study.real_drive.limit, tmp / "limit_gap.png")
        plot_valley(study.valley, tmp / VALLEY_FIGURE)
        plot_shaping_robustness(study.shaping, tmp / ROBUSTNESS_FIGURE)
        rep = report(study, tmp, summary)
        (tmp / "report.md").write_text(rep.markdown())
        (tmp / "report.html").write_text(rep.html())
        write_json(tmp / "summary.json", summary)
    return summary


def headline_table(rows: list[dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """The headline table (README and report): paper vs agrosim, in mm."""
    header = [
        "variant",
        "v_max [m/s]",
        "paper max Δp_z [mm]",
        "MuJoCo max |Δp| x, y, z [mm]",
        "analytic max |Δp| x, y, z [mm]",
        "Δp_z vs paper",
    ]
    body = [
        [
            r["variant"],
            f"{TABLE1_VARIANTS[r['variant']][0]:g}",
            _mm(r["paper_dz_m"]),
            ", ".join(_mm(x) for x in r["mujoco_m"]),
            ", ".join(_mm(x) for x in r["analytic_m"]),
            _pct(r["rel_diff_z"]),
        ]
        for r in rows
    ]
    return header, body


def remedies_table(summary: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """README table: variant III's max ‖Δp‖ per compensation and model error, 1 mm frontier."""
    robust = summary["robustness"]
    perts = list(dict.fromkeys(r["perturbation"] for r in robust))
    cell = {
        (r["compensation"], r["perturbation"]): r["max_norm_error_m"]
        for r in robust
        if r["variant"] == "III"
    }
    tol = f"{1e3 * TOLERANCES_M[0]:g}mm"
    rows = []
    for comp in COMPENSATION.values:
        f1 = summary["frontier_mps"][f"{comp}@{tol}"]
        why = summary["frontier_reasons"][f"{comp}@{tol}"]
        rows.append(
            [f"`{comp}`", *(f"{1e3 * cell[(comp, p)]:.3f}" for p in perts), _limit(f1, why)]
        )
    return [
        "remedy",
        *(f"III, {p} [mm]" for p in perts),
        f"v_max within {tol.replace('mm', ' mm')} (nominal)",
    ], rows


def default_scenario_matches(best: dict[str, str]) -> bool:
    """Whether the project's default scenario uses the study's closest choices (equations aside)."""
    s = Scenario()
    return all(getattr(s, k) == v for k, v in best.items() if k != "equations")


def report(study: Reproduction, folder: Path, summary: dict[str, Any] | None = None) -> Report:
    """The whole report; its figures are already in ``folder``."""
    import mujoco
    import pinocchio
    import scipy

    arm = study.arm
    s0 = study.runs_mujoco["I"].scenario
    paper = " / ".join(f"{1e3 * PAPER_MAX_DZ_M[v]:g}" for v in TABLE1_VARIANTS)
    rep = Report("agrosim: reproduction of Graboś & Boryga's agro-robot positioning study")
    rep.paragraph(
        f"Project defaults: damper `{s0.damper}`, profile `{s0.profile}`, IK branch "
        f"`{s0.branch}`, initial state `{s0.initial}`, {choices.DEFAULT_EQUATIONS} equations. "
        f"The whole study ran in **{study.elapsed_s:.1f} s** on this machine "
        f"({platform.processor() or platform.machine()})."
    )
    rep.heading("Published maxima against agrosim")
    rep.table(*headline_table(study.headline()))
    rep.paragraph(
        "Max |Δp| over the motion 0 ≤ t ≤ T, Δp = p_realised − p_commanded. The paper "
        "publishes only the z maxima."
    )
    for v in TABLE1_VARIANTS:
        rep.figure(
            folder / FIGURES[v],
            f"Fig. {FIGURE_OF_VARIANT[v]} replica: positioning error of P, variant {v} "
            "(MuJoCo solid, analytic model dashed)",
        )
    rep.heading("The paper's claims, one by one")
    rep.table(
        ["claim", "verdict", "evidence (project defaults)"],
        [[c.claim, f"**{c.verdict}**", c.evidence] for c in study.claims],
    )
    rep.blocks += ring_section(study).blocks
    rep.heading("Open modelling choices, measured")
    rep.paragraph(
        "Full factorial over the choices the paper leaves open; max |Δp_z| over the "
        f"motion per variant against {paper} mm, best first."
    )
    names = [c.name for c in (*SCENARIO_FACTORS, choices.EQUATIONS)]
    rows = [
        [
            *(str(c.choice[n]) for n in names),
            *(_mm(x) for x in c.max_dz_m),
            *(_pct(x) for x in c.rel_diff),
            f"{100 * c.worst_rel:.1f} %",
        ]
        for c in study.choices
    ]
    rep.table(
        [
            *names,
            *(f"{v} [mm]" for v in TABLE1_VARIANTS),
            *(f"{v} vs paper" for v in TABLE1_VARIANTS),
            "worst",
        ],
        rows,
    )
    best = study.best
    within = [c for c in study.choices if c.reproduces]
    tol = f"{100 * REPRODUCTION_TOLERANCE:.0f} %"
    if within:
        rep.paragraph(f"{len(within)} combination(s) reproduce all three maxima within {tol}.")
    else:
        rep.paragraph(
            f"**No combination reproduces all three published maxima within {tol}.** "
            "The closest is "
            + ", ".join(f"{n} `{best.choice[n]}`" for n in names)
            + f": {', '.join(_pct(x) for x in best.rel_diff)} for "
            f"{', '.join(TABLE1_VARIANTS)} (worst {100 * best.worst_rel:.1f} %). The damper "
            "reading decides: with `absolute` the damper brakes the moving link against the "
            "ground, a lag c θ̇ / k that grows with speed as the paper's numbers do; with "
            "`relative` the errors grow far less with speed (per axis in the next section)."
        )
    summary = summary if summary is not None else study.summary()
    rep.blocks += _choice_effects_section(summary).blocks
    rep.blocks += _fit_section(summary, folder).blocks
    rep.heading("Errata of the printed model (Pinocchio audit)")
    rep.table(
        ["item", "status", "max rel error", "corrected", "note"],
        [
            [
                f"`{i['id']}`",
                i["status"],
                f"{i['max_rel_error']:.1e}",
                i["corrected"] or "—",
                i["note"],
            ]
            for i in study.audit["items"]
        ],
    )
    rep.paragraph(
        "Printed vs corrected equations (1)–(3), largest pointwise gap of Δp x, y, z: "
        + "; ".join(
            f"{r['variant']}: " + ", ".join(_mm(x) for x in r["max_pointwise_gap_m"]) + " mm"
            for r in study.audit["consequence"]
        )
        + "."
    )
    rep.blocks += _compensation_section(study, folder, summary).blocks
    rep.blocks += shaping_section(study, folder).blocks
    rep.blocks += real_drive_section(summary, folder).blocks
    mj = study.runs_mujoco["I"].settings
    an = study.runs_analytic["I"].settings
    rep.heading("Settings")
    rep.bullets(
        [
            f"MuJoCo {mujoco.__version__}: integrator {mj['integrator']}, step "
            f"{mj['timestep_s'] * 1e3:g} ms, command held at each step's {mj['control_timing']}",
            f"analytic model: scipy {scipy.__version__} {an['method']}, rtol {an['rtol']:g}, "
            f"atol {an['atol']:g}",
            f"factorial, fit, compensations and the real drive: batched analytic engine, RK4 "
            f"{choices.RK4_TIMESTEP_S * 1e3:g} ms (steps end at the profile's breakpoints and, for "
            "a two-inertia drive, at the torque clip's switches)",
            f"Pinocchio {pinocchio.__version__}; numpy {np.__version__}",
            f"output samples every {mj['sample_period_s'] * 1e3:g} ms; g = {arm.g:g} m/s²",
        ]
    )
    return rep


def _compensation_section(study: Reproduction, folder: Path, summary: dict[str, Any]) -> Report:
    """Beyond the paper: what each compensation achieves, nominal and perturbed; the frontier."""
    rep = Report("")
    gamma = choices.FEEDBACK_GAIN
    rep.heading("Beyond the paper: command shaping that removes the compliance error")
    rep.paragraph(
        "Compensations (`--compensation`): `static` pre-compensates the static deflection, "
        "θ_cmd = θ_ref + K⁻¹G(θ_ref); `feedforward` inverts the compliant-joint model with "
        "Pinocchio's `rnea` along the reference (the link angle is a flat output), damper "
        f"included; `feedback` adds link-side feedback θ_cmd = θ_ff + {gamma:g} (θ_ref − θ), the "
        "practitioner's answer to an imperfect model. Max ‖Δp‖ over the motion [mm], batched "
        "analytic engine; model errors are the controller's (the plant keeps its true values)."
    )
    robust = study.robustness
    perts = list(dict.fromkeys(r["perturbation"] for r in robust))
    cell = {
        (r["compensation"], r["perturbation"], r["variant"]): r["max_norm_error_m"] for r in robust
    }
    rows = [
        [comp, v] + [f"{1e3 * cell[(comp, p, v)]:.4f}" for p in perts]
        for comp in COMPENSATION.values
        for v in TABLE1_VARIANTS
    ]
    rep.table(["compensation", "variant", *perts], rows)
    front, front_err = study.frontier, study.frontier_model_error
    rep.heading("Speed–accuracy frontier")
    rep.paragraph(
        f"Largest v_max (a_max = {choices.AMAX_PER_VMAX_PER_S:g} s⁻¹ · v_max, Table 1's path) "
        "whose max ‖Δp‖ over the motion stays within each tolerance; grid search then bisection "
        "on the batched engine. "
        + findings.joint_speed_sentence(summary)
        + " The paper's ideal drive has no torque or speed limit: a frontier that does not stop "
        "in the searched range stops nowhere for it (the real drive below is where limits come "
        "in)."
    )
    error = FRONTIER_MODEL_ERROR[len("stiffness ") :]
    rows = [
        [comp]
        + [_limit(front.limit_mps[(comp, t)], front.reason[(comp, t)]) for t in TOLERANCES_M]
        + [
            _limit(front_err.limit_mps[(comp, t)], front_err.reason[(comp, t)])
            if (comp, t) in front_err.limit_mps
            else "—"
            for t in TOLERANCES_M
        ]
        for comp in COMPENSATION.values
    ]
    head = [f"{1e3 * t:g} mm" for t in TOLERANCES_M]
    rep.table(
        [
            "compensation",
            *(f"{h}, nominal" for h in head),
            *(f"{h}, controller k {error}" for h in head),
        ],
        rows,
    )
    rep.figure(folder / "frontier.png", "Max ‖Δp‖ against v_max per compensation, nominal model")
    rep.figure(
        folder / "frontier_model_error.png",
        f"The same for feedforward and feedback, the controller's drive stiffness {error} off",
    )
    return rep


def _choice_effects_section(summary: dict[str, Any]) -> Report:
    """What each open choice changes: every variant's per-axis maxima and max ‖Δp‖."""
    rep = Report("")
    rep.heading("What each open choice changes")
    rep.paragraph(
        "From the factorial: each choice switched away from its default, every other choice at "
        "its default; the change of each variant's maxima over the motion [mm], and the largest "
        "change of any of them over every combination of the other choices."
    )
    rep.table(*findings.effects_table(summary))
    rep.bullets(
        [findings.relative_damper_sentence(summary)]
        + [
            findings.largest_change_sentence(e) + "."
            for e in summary["choice_effects"]
            if e["choice"] != "damper"
        ]
    )
    return rep


def _fit_section(summary: dict[str, Any], folder: Path) -> Report:
    """The fit of k and c: a hypothesis, its valley (identifiability) and its modes."""
    rep = Report("")
    rep.heading("Hypothesis: a fit of the drives, and what the data pin down")
    rep.paragraph(
        "**Hypothesis** (a fit, not a finding of the paper). "
        + findings.fit_choices_sentence(summary)
        + " "
        + findings.fit_sentence(summary)
        + " The published numbers behave like a static part plus a part proportional to speed; "
        "they imply a smaller static deflection and a larger damper lag c/k than the printed "
        "values give."
    )
    rep.paragraph(findings.valley_sentence(summary))
    rep.figure(
        folder / VALLEY_FIGURE,
        "Misfit of the three published maxima over k and c/k (interpolated), with the "
        "misfit levels, the simulated grid and the fit",
    )
    rep.paragraph(
        "Linearised modes of the arm at rest (`agrosim.physics.modes.paper_drive_modes`) at "
        "the start and end of Table 1's path, with the printed and with the fitted drives:"
    )
    rep.table(*findings.modes_table(summary))
    rep.paragraph(findings.modes_sentence(summary))
    return rep

"""``agrosim reproduce``: the paper's study end to end, as an honest report.

Runs the three Table 1 variants on both engines, the Pinocchio audit, the factorial over the
open modelling choices and a two-parameter fit, checks each of the paper's claims against
numbers, and writes ``report.md`` and a self-contained ``report.html`` with the figures.
"""

from __future__ import annotations

import platform
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import minimize
from tqdm import tqdm

from agrosim.engines import simulate_analytic, simulate_mujoco
from agrosim.engines.mujoco import DEFAULT_INTEGRATOR, DEFAULT_TIMESTEP_S
from agrosim.model import load_parameters
from agrosim.output import staged_output, write_json
from agrosim.plots import plot_errors
from agrosim.remedies import REMEDIES, TOLERANCES_M, frontier, plot_frontier, robustness
from agrosim.report import Report
from agrosim.result import SimulationResult
from agrosim.scenario import TABLE1_VARIANTS, Scenario, variant
from agrosim.study import (
    PAPER_MAX_DZ_M,
    REPRODUCTION_TOLERANCE,
    ChoiceResult,
    choice_study,
    dominant_frequency_hz,
    modal_frequencies,
    quasi_steady_error,
    scan,
    static_error,
)
from agrosim.validate import build_report

AXES = "xyz"


def _mm(x: float) -> str:
    return f"{1e3 * x:.3f}"


def _pct(x: float) -> str:
    return f"{100 * x:+.1f} %"


def fit_drives(arm: Any, choice: dict[str, str]) -> ChoiceResult:
    """Stiffness and damping that bring the three maxima closest to the paper (a hypothesis).

    Nelder–Mead on (log k, log c) minimising the largest relative difference.
    """
    base = Scenario(**{k: v for k, v in choice.items() if k != "equations"})  # type: ignore[arg-type]

    def run(x: np.ndarray) -> ChoiceResult:
        k, c = np.exp(x)
        return scan(
            arm,
            replace(base, stiffness_nm_per_rad=float(k)),
            "derived",
            "damping_nms_per_rad",
            np.array([c]),
        )[0]

    def worst(x: np.ndarray) -> float:
        return run(x).worst_rel

    best = minimize(
        worst,
        np.log([50000.0, 800.0]),
        method="Nelder-Mead",
        options={"xatol": 1e-3, "fatol": 1e-4, "maxiter": 120},
    )
    return run(best.x)


def _claims(arm: Any, runs: dict[str, SimulationResult]) -> list[list[str]]:
    """Each qualitative claim of the paper, its verdict and the evidence."""
    rows = []
    maxima = {v: r.max_abs_error_m(r.duration_s) for v, r in runs.items()}
    largest = {v: AXES[int(np.argmax(m))] for v, m in maxima.items()}
    ok = all(a == "z" for a in largest.values())
    rows.append(
        [
            "In every variant the largest error is along z",
            _verdict(ok),
            "largest axis per variant: "
            + ", ".join(f"{v}: {a} ({_mm(maxima[v].max())} mm)" for v, a in largest.items()),
        ]
    )
    dz = [maxima[v][2] for v in TABLE1_VARIANTS]
    ok = dz[0] < dz[1] < dz[2]
    rows.append(
        [
            "Errors grow with speed (max Δp_z: I < II < III)",
            _verdict(ok),
            "max |Δp_z| = " + " / ".join(f"{_mm(x)}" for x in dz) + " mm",
        ]
    )
    statics, inertia, damper = {}, {}, {}
    for v, r in runs.items():
        sel = r.t <= r.duration_s
        statics[v] = np.abs(static_error(arm, r.scenario, r.t[sel])[:, 2]).max()
        parts = quasi_steady_error(arm, r.scenario, r.t[sel])
        inertia[v] = np.abs(parts["inertia"][:, 2]).max()
        damper[v] = np.abs(parts["damper"][:, 2]).max()
    share = {v: statics[v] / maxima[v][2] for v in runs}
    rows.append(
        [
            "The z error is caused mostly by the static deflection of the drives",
            _partial({v: share[v] >= 0.5 for v in runs}),
            "static |Δp_z| / max |Δp_z|: "
            + ", ".join(
                f"{v}: {_mm(statics[v])} / {_mm(maxima[v][2])} mm = {100 * share[v]:.0f} %"
                for v in runs
            ),
        ]
    )
    ok = inertia["III"] > damper["III"] and inertia["I"] < inertia["II"] < inertia["III"]
    rows.append(
        [
            "The growth with speed comes mainly from larger inertial forces",
            _verdict(ok),
            "quasi-steady z error from inertia vs from the damper: "
            + ", ".join(f"{v}: {_mm(inertia[v])} vs {_mm(damper[v])} mm" for v in runs),
        ]
    )
    r = runs["III"]
    s = r.scenario
    ta, _, T = s.path.profile.breakpoints_s
    # Quasi-steady error: the exact static deflection plus the linearised inertial and damper
    # parts; what remains is the transient the paper calls damped natural oscillations.
    parts = quasi_steady_error(arm, s, r.t)
    residual = r.error - (static_error(arm, s, r.t) + parts["inertia"] + parts["damper"])
    cruise = (r.t > ta + 0.1) & (r.t < T - ta)
    start = r.t <= ta + 0.1
    tail = r.t > T
    amp = {
        name: np.abs(residual[m]).max()
        for name, m in (("start", start), ("cruise", cruise), ("tail", tail))
    }
    axis = int(np.argmax(np.abs(residual[tail]).max(axis=0)))
    f_meas = dominant_frequency_hz(r.t[tail], residual[tail, axis])
    f_modes, zeta = modal_frequencies(arm, s, r.q[-1])
    nearest = int(np.argmin(np.abs(f_modes - f_meas)))
    half = r.t[tail].size // 2
    decays = (
        np.abs(residual[tail][half:, axis]).max() < 0.5 * np.abs(residual[tail][:half, axis]).max()
    )
    ok = (
        amp["cruise"] < 0.5 * min(amp["start"], amp["tail"])
        and abs(f_meas - f_modes[nearest]) <= 0.15 * f_modes[nearest]
        and decays
    )
    rows.append(
        [
            "In steady motion the error follows the configuration; at start and braking "
            "damped natural oscillations appear",
            _verdict(ok),
            f"variant III, error minus its quasi-steady part: max {_mm(amp['start'])} mm at "
            f"start, {_mm(amp['cruise'])} mm in cruise, {_mm(amp['tail'])} mm after braking;"
            f" after braking it rings at {f_meas:.2f} Hz (axis {AXES[axis]}) against the "
            f"linearised arm's damped mode of {f_modes[nearest]:.2f} Hz (ζ = "
            f"{zeta[nearest]:.2f}), and it {'decays' if decays else 'does not decay'}",
        ]
    )
    return rows


def _verdict(ok: bool) -> str:
    return "**holds**" if ok else "**does not hold**"


def _partial(per_variant: dict[str, bool]) -> str:
    """``holds``, ``does not hold``, or ``holds for I only`` and the like."""
    held = [v for v, ok in per_variant.items() if ok]
    if len(held) in (0, len(per_variant)):
        return _verdict(bool(held))
    return f"**holds for {' and '.join(held)} only**"


def run_reproduction(
    out: str | Path, progress: bool = True, compensation: str = "none"
) -> dict[str, Any]:
    """Run the whole study and write the report into ``out``; returns its headline numbers.

    ``compensation`` shapes the drive command of the three Table 1 runs (the paper's setup is
    ``none``); the modelling-choice study always uses the paper's setup.
    """
    t_start = time.perf_counter()
    arm = load_parameters()
    stages = tqdm(total=7, desc="reproduce", disable=not progress, unit="stage")
    runs_mj: dict[str, SimulationResult] = {}
    runs_an: dict[str, SimulationResult] = {}
    for v in TABLE1_VARIANTS:
        stages.set_postfix_str(f"variant {v} on MuJoCo and the analytic model")
        runs_mj[v] = simulate_mujoco(variant(v, compensation=compensation))
        runs_an[v] = simulate_analytic(variant(v, compensation=compensation))
    stages.update()
    stages.set_postfix_str("Pinocchio audit")
    audit = build_report()
    stages.update()
    stages.set_postfix_str("factorial over the modelling choices")
    choices = choice_study(arm)
    stages.update()
    stages.set_postfix_str("fitting k and c to the published maxima")
    best = choices[0]
    fit = fit_drives(arm, {**best.choice, "equations": "derived"})
    stages.update()
    stages.set_postfix_str("checking the claims")
    claims = _claims(arm, runs_mj)
    stages.update()
    stages.set_postfix_str("remedies: robustness and speed–accuracy frontier")
    robust = robustness()
    front = frontier()
    front_err = frontier(remedies=("feedforward", "feedback"), perturbation=FRONTIER_ERROR)
    stages.update()
    stages.set_postfix_str("writing the report")
    elapsed = time.perf_counter() - t_start
    headline = headline_rows(runs_mj, runs_an)
    summary = {
        "headline": headline,
        "best_choice": {**best.choice, "max_dz_m": best.max_dz_m, "rel_diff": best.rel_diff},
        "any_within_5_percent": any(c.reproduces for c in choices),
        "fit": {"choice": fit.choice, "max_dz_m": fit.max_dz_m, "rel_diff": fit.rel_diff},
        "claims": [{"claim": c[0], "verdict": c[1].strip("*"), "evidence": c[2]} for c in claims],
        "compensation": compensation,
        "robustness": robust,
        "frontier_mps": {f"{r}@{1e3 * tol:g}mm": v for (r, tol), v in front.limit_mps.items()},
        "frontier_with_model_error_mps": {
            f"{r}@{1e3 * tol:g}mm": v for (r, tol), v in front_err.limit_mps.items()
        },
        "elapsed_s": elapsed,
    }
    with staged_output(out) as tmp:
        figures = []
        for v in TABLE1_VARIANTS:
            path = tmp / f"fig{ {'I': 2, 'II': 3, 'III': 4}[v] }_variant_{v}.png".replace(" ", "")
            plot_errors([runs_mj[v], runs_an[v]], path)
            figures.append((v, path))
        rep = _report(runs_mj, choices, fit, claims, audit, figures, elapsed, headline)
        plot_frontier(front, tmp / "frontier.png")
        plot_frontier(front_err, tmp / "frontier_model_error.png")
        extra = _remedies_report(robust, front, front_err, tmp)
        at = rep.blocks.index(("h2", "Settings"))
        rep.blocks[at:at] = extra.blocks
        (tmp / "report.md").write_text(rep.markdown())
        (tmp / "report.html").write_text(rep.html())
        write_json(tmp / "summary.json", summary)
    stages.update()
    stages.close()
    return summary


FRONTIER_ERROR = "stiffness −10 %"
"""The controller-model error of the second frontier (the worst one for the feedforward)."""


def _limit(v: float | None) -> str:
    if v is None:
        return "not even at 0.05 m/s"
    if v == float("inf"):
        return "> 12 m/s (searched up to 12)"
    return f"{v:.3g} m/s"


def _remedies_report(
    robust: list[dict[str, Any]], front: Any, front_err: Any, folder: Path
) -> Report:
    """The section on the remedies: what each achieves, nominal and perturbed; the frontier."""
    rep = Report("")
    rep.heading("Beyond the paper: command shaping that removes the compliance error")
    rep.paragraph(
        "Remedies (`--compensation`): `static` pre-compensates the static deflection, "
        "θ_cmd = θ_ref + K⁻¹G(θ_ref); `feedforward` inverts the compliant-joint model with "
        "Pinocchio's `rnea` along the reference (the link angle is a flat output), damper "
        "included; `feedback` adds link-side feedback θ_cmd = θ_ff + 4 (θ_ref − θ), the "
        "practitioner's answer to an imperfect model. Max ‖Δp‖ over the motion [mm], batched "
        "analytic engine; model errors are the controller's (the plant keeps its true values)."
    )
    perts = list(dict.fromkeys(r["perturbation"] for r in robust))
    remedies = list(dict.fromkeys(r["remedy"] for r in robust))
    cell = {(r["remedy"], r["perturbation"], r["variant"]): r["max_norm_error_m"] for r in robust}
    rows = []
    for rem in remedies:
        for v in TABLE1_VARIANTS:
            rows.append([rem, v] + [f"{1e3 * cell[(rem, p, v)]:.4f}" for p in perts])
    rep.table(["remedy", "variant", *perts], rows)
    rep.heading("Speed–accuracy frontier")
    rep.paragraph(
        "Largest v_max (a_max = 5 s⁻¹ · v_max, Table 1's path) whose max ‖Δp‖ over the motion "
        "stays within each tolerance; grid search then bisection on the batched engine. The "
        f"path commands a joint faster than 2π rad/s from v_max ≈ "
        f"{front.joint_speed_limit_mps:.3g} m/s on."
    )
    rows = []
    for rem in REMEDIES:
        rows.append(
            [rem]
            + [_limit(front.limit_mps[(rem, tol)]) for tol in TOLERANCES_M]
            + [
                _limit(front_err.limit_mps[(rem, tol)])
                if (rem, tol) in front_err.limit_mps
                else "—"
                for tol in TOLERANCES_M
            ]
        )
    head = [f"{1e3 * t:g} mm" for t in TOLERANCES_M]
    rep.table(
        [
            "remedy",
            *(f"{h}, nominal" for h in head),
            *(f"{h}, controller k {FRONTIER_ERROR[len('stiffness ') :]}" for h in head),
        ],
        rows,
    )
    rep.figure(folder / "frontier.png", "Max ‖Δp‖ against v_max per remedy, nominal model")
    rep.figure(
        folder / "frontier_model_error.png",
        f"The same for feedforward and feedback, the controller's drive stiffness "
        f"{FRONTIER_ERROR[len('stiffness ') :]} off",
    )
    return rep


def headline_rows(
    runs_mj: dict[str, SimulationResult], runs_an: dict[str, SimulationResult]
) -> list[dict[str, Any]]:
    """Per variant: the paper's max Δp_z and both engines' max |Δp| per axis over the motion."""
    rows = []
    for v in TABLE1_VARIANTS:
        m = runs_mj[v].max_abs_error_m(runs_mj[v].duration_s)
        a = runs_an[v].max_abs_error_m(runs_an[v].duration_s)
        rows.append(
            {
                "variant": v,
                "paper_dz_m": PAPER_MAX_DZ_M[v],
                "mujoco_m": m.tolist(),
                "analytic_m": a.tolist(),
                "rel_diff_z": float((m[2] - PAPER_MAX_DZ_M[v]) / PAPER_MAX_DZ_M[v]),
            }
        )
    return rows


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


def _report(
    runs: dict[str, SimulationResult],
    choices: list[ChoiceResult],
    fit: ChoiceResult,
    claims: list[list[str]],
    audit: dict[str, Any],
    figures: list[tuple[str, Path]],
    elapsed: float,
    headline: list[dict[str, Any]],
) -> Report:
    import mujoco
    import pinocchio
    import scipy

    s0 = runs["I"].scenario
    rep = Report("agrosim: reproduction of Graboś & Boryga's agro-robot positioning study")
    best = choices[0]
    rep.paragraph(
        f"Project defaults: damper `{s0.damping}`, profile `{s0.profile}`, IK branch "
        f"`{s0.branch}`, initial state `{s0.initial}`, corrected equations. The whole study ran "
        f"in **{elapsed:.1f} s** on this machine ({platform.processor() or platform.machine()})."
    )
    rep.heading("Published maxima against agrosim")
    rep.table(*headline_table(headline))
    rep.paragraph(
        "Max |Δp| over the motion 0 ≤ t ≤ T, Δp = p_realised − p_commanded. The paper "
        "publishes only the z maxima."
    )
    for v, path in figures:
        rep.figure(
            path,
            f"Fig. {({'I': 2, 'II': 3, 'III': 4})[v]} replica: positioning error "
            f"of P, variant {v} (MuJoCo solid, analytic model dashed)",
        )
    rep.heading("The paper's claims, one by one")
    rep.table(["claim", "verdict", "evidence (project defaults)"], claims)
    rep.heading("Open modelling choices, measured")
    rep.paragraph(
        "Full factorial over the choices the paper leaves open; max |Δp_z| over the "
        "motion per variant against 5.836 / 23 / 45 mm, best first."
    )
    rows = []
    for c in choices:
        ch = c.choice
        rows.append(
            [
                ch["damping"],
                ch["profile"],
                ch["branch"],
                ch["initial"],
                ch["equations"],
                *(_mm(x) for x in c.max_dz_m),
                *(_pct(x) for x in c.rel_diff),
                f"{100 * c.worst_rel:.1f} %",
            ]
        )
    rep.table(
        [
            "damping",
            "profile",
            "branch",
            "initial",
            "equations",
            "I [mm]",
            "II [mm]",
            "III [mm]",
            "I vs paper",
            "II vs paper",
            "III vs paper",
            "worst",
        ],
        rows,
    )
    within = [c for c in choices if c.reproduces]
    if within:
        rep.paragraph(
            f"{len(within)} combination(s) reproduce all three maxima within "
            f"{100 * REPRODUCTION_TOLERANCE:.0f} %."
        )
    else:
        rep.paragraph(
            f"**No combination reproduces all three published maxima within "
            f"{100 * REPRODUCTION_TOLERANCE:.0f} %.** The closest is damper "
            f"`{best.choice['damping']}`, profile `{best.choice['profile']}`, branch "
            f"`{best.choice['branch']}`, initial `{best.choice['initial']}`, equations "
            f"`{best.choice['equations']}`: {', '.join(_pct(x) for x in best.rel_diff)} for "
            f"I, II, III (worst {100 * best.worst_rel:.1f} %). The damper reading decides: with "
            "`absolute` the damper brakes the moving link against the ground, a lag c θ̇ / k that "
            "grows with speed as the paper's numbers do; with `relative` the errors barely grow."
        )
    rep.paragraph(
        f"**Hypothesis** (a fit, not a finding of the paper): with the closest choices, drive "
        f"stiffness k = {float(fit.choice['stiffness_nm_per_rad']):.0f} N·m/rad and damping "
        f"c = {float(fit.choice['damping_nms_per_rad']):.0f} N·m·s/rad give "
        f"{' / '.join(_mm(x) for x in fit.max_dz_m)} mm "
        f"({', '.join(_pct(x) for x in fit.rel_diff)}). The published numbers behave like a "
        "static part plus a part proportional to speed; they imply a smaller static deflection "
        "and a larger damper lag c/k than the printed k = 25 000 N·m/rad, c = 200 N·m·s/rad give."
    )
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
            for i in audit["items"]
        ],
    )
    cons = audit["consequence"]
    rep.paragraph(
        "Printed vs corrected equations (1)–(3), largest pointwise gap of Δp x, y, z: "
        + "; ".join(
            f"{r['variant']}: " + ", ".join(_mm(x) for x in r["max_pointwise_gap_m"]) + " mm"
            for r in cons
        )
        + "."
    )
    rep.heading("Settings")
    rep.bullets(
        [
            f"MuJoCo {mujoco.__version__}: integrator {DEFAULT_INTEGRATOR}, step "
            f"{DEFAULT_TIMESTEP_S * 1e3:g} ms, command held at each step's midpoint",
            f"analytic model: scipy {scipy.__version__} DOP853, rtol 1e-10, atol 1e-12",
            "factorial and fit: batched analytic engine, RK4 0.5 ms",
            f"Pinocchio {pinocchio.__version__}; numpy {np.__version__}",
            f"output samples every 1 ms; g = {load_parameters().g} m/s²",
        ]
    )
    return rep


def default_scenario_matches(best: dict[str, str]) -> bool:
    """Whether the project's default scenario uses the study's closest choices (equations aside)."""
    s = Scenario()
    return all(getattr(s, k) == v for k, v in best.items() if k != "equations")


def remedies_table(summary: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """README table: variant III's max ‖Δp‖ per remedy and model error, and the 1 mm frontier."""
    robust = summary["robustness"]
    perts = list(dict.fromkeys(r["perturbation"] for r in robust))
    cell = {
        (r["remedy"], r["perturbation"]): r["max_norm_error_m"]
        for r in robust
        if r["variant"] == "III"
    }
    rows = []
    for rem in REMEDIES:
        f1 = summary["frontier_mps"][f"{rem}@1mm"]
        rows.append([f"`{rem}`", *(f"{1e3 * cell[(rem, p)]:.3f}" for p in perts), _limit(f1)])
    return ["remedy", *(f"III, {p} [mm]" for p in perts), "v_max within 1 mm (nominal)"], rows

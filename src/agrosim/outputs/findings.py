"""The reproduction's findings in words, rendered from its ``summary.json`` dictionary.

One function per statement, used by the report (:mod:`agrosim.outputs.reproduction_report`) and
by the README's generated blocks (:mod:`agrosim.outputs.readme`), so that every number either
quotes comes from the same run's summary: none is typed into prose.
"""

from __future__ import annotations

from typing import Any

from agrosim import choices
from agrosim.choices import (
    FIT_MISFIT_LEVELS,
    FRONTIER_MODEL_ERROR,
    JOINT_SPEED_LIMIT_RAD_S,
    MODELLING_CHOICES,
    PAPER_MAX_DZ_M,
    REPRODUCTION_TOLERANCE,
    TABLE1_VARIANTS,
    TOLERANCES_M,
)

AXIS_NAMES = {"x": "max |Δp_x|", "y": "max |Δp_y|", "z": "max |Δp_z|", "norm": "max ‖Δp‖"}
"""The four maxima each variant is judged by, in words."""
VARIANTS = tuple(TABLE1_VARIANTS)


def sig(x: float, digits: int = 3) -> str:
    """``x`` to ``digits`` significant digits, thousands grouped by a thin space (62 500)."""
    text = f"{float(f'{x:.{digits}g}'):,.{max(0, digits - 1 - _exponent(x))}f}"
    return text.replace(",", " ")


def _exponent(x: float) -> int:
    return int(f"{abs(x):e}".split("e")[1]) if x else 0


def mm(x: float, decimals: int = 3) -> str:
    """A length [m] in mm with ``decimals`` decimals."""
    return f"{1e3 * x:.{decimals}f}"


def length(x: float) -> str:
    """A length [m] with its unit, mm down to 10 µm, then µm, then nm."""
    if abs(x) >= 1e-5:
        return f"{1e3 * x:.3g} mm"
    if abs(x) >= 1e-8:
        return f"{1e6 * x:.3g} µm"
    return f"{1e9 * x:.3g} nm"


def length_range(lo: float, hi: float) -> str:
    """Two lengths [m] as ``lo–hi unit`` (mm with two decimals when both are ≥ 10 µm)."""
    if min(abs(lo), abs(hi)) >= 1e-5:
        return f"{1e3 * lo:.2f}–{1e3 * hi:.2f} mm"
    return f"{length(lo)} to {length(hi)}"


def wrap(text: str, indent: str = "") -> str:
    """``text`` wrapped at 100 columns, continuation lines indented by ``indent``."""
    import re
    import textwrap

    glue = "\x00"  # a space no line may break at: inside code spans, number and unit, "a = b"
    text = re.sub(r"`[^`]*`", lambda m: m.group(0).replace(" ", glue), text)
    text = re.sub(r"(\d) (?=[%a-zA-Zµ°×])", rf"\1{glue}", text)
    text = text.replace(" = ", f"{glue}={glue}")
    wrapped = textwrap.fill(
        text, 100, subsequent_indent=indent, break_long_words=False, break_on_hyphens=False
    )
    return wrapped.replace(glue, " ")


def pct(x: float, decimals: int = 1) -> str:
    """A fraction as a percentage, e.g. ``2.4 %``."""
    return f"{100 * x:.{decimals}f} %"


def _ratio(a: float, b: float) -> str:
    return f"×{a / b:.1f}"


def _effect(summary: dict[str, Any], choice: str) -> dict[str, Any]:
    return next(e for e in summary["choice_effects"] if e["choice"] == choice)


# --- The published maxima, the factorial and the fit ---------------------------------------------


def reproduction_sentence(summary: dict[str, Any]) -> str:
    """How far each variant's max |Δp_z| is from the paper's, and the factorial's verdict."""
    parts = []
    for row in summary["headline"]:
        r = row["rel_diff_z"]
        parts.append(f"variant {row['variant']} {pct(abs(r))} {'below' if r < 0 else 'above'}")
    f = summary["factorial"]
    tol = pct(REPRODUCTION_TOLERANCE, 0)
    verdict = (
        f"**No combination of the paper's open modelling choices reproduces all three within "
        f"{tol}** ({f['combinations']} combinations measured, the closest "
        f"{pct(f['best_worst_rel'])} off in its worst variant)."
        if not summary["any_within_tolerance"]
        else f"Some combination of the open modelling choices reproduces all three within {tol}."
    )
    return "Against the published max |Δp_z|: " + ", ".join(parts) + ". " + verdict


def _fit_values(summary: dict[str, Any]) -> tuple[float, float, float]:
    fit = summary["fit"]
    k = float(fit["choice"]["stiffness_nm_per_rad"])
    c = float(fit["choice"]["damping_nms_per_rad"])
    return k, c, max(abs(x) for x in fit["rel_diff"])


def fit_choices_sentence(summary: dict[str, Any]) -> str:
    """Which scenario choices and equations the fit used, against the factorial's closest."""
    fit, best = summary["fit"]["choice"], summary["best_choice"]
    scen = ", ".join(
        f"{c.name} `{fit[c.name]}`" for c in MODELLING_CHOICES if c.name != "equations"
    )
    same = all(fit[c.name] == best[c.name] for c in MODELLING_CHOICES if c.name != "equations")
    return (
        f"The fit used {scen}"
        + (" (the factorial's closest combination's)" if same else "")
        + f" with the `{fit['equations']}` equations"
        + (
            f"; the factorial's closest combination used the `{best['equations']}` ones"
            if best["equations"] != fit["equations"]
            else ""
        )
        + ". Every drive gets the same k and c."
    )


def fit_sentence(summary: dict[str, Any]) -> str:
    """The fit's k and c, what they give, and the printed values."""
    k, c, worst = _fit_values(summary)
    paper = summary["paper_drives"]
    dz = " / ".join(mm(x) for x in summary["fit"]["max_dz_m"])
    rel = ", ".join(f"{100 * x:+.1f} %" for x in summary["fit"]["rel_diff"])
    return (
        f"Nelder–Mead on (ln k, ln c), minimising the misfit (the largest |relative difference| "
        f"of the three max |Δp_z| from the paper's), finds k = {sig(k)} N·m/rad and "
        f"c = {sig(c)} N·m·s/rad (c/k = {1e3 * c / k:.2f} ms): {dz} mm ({rel}; misfit "
        f"{pct(worst, 2)}), against the printed k = {sig(paper['stiffness_nm_per_rad'])} N·m/rad, "
        f"c = {sig(paper['damping_nms_per_rad'])} N·m·s/rad "
        f"(c/k = {1e3 * paper['damping_nms_per_rad'] / paper['stiffness_nm_per_rad']:.2f} ms)."
    )


def _bound(x: float | None, scale: float, fmt: str, edge: str) -> str:
    return edge if x is None else format(scale * x, fmt)


def _region(summary: dict[str, Any], level: float) -> dict[str, Any]:
    return next(r for r in summary["fit_valley"]["regions"] if r["misfit"] == level)


def region_text(summary: dict[str, Any], level: float, what: str) -> str:
    """``lo–hi unit`` of k (``what = "k"``, kN·m/rad) or c/k (``"lag"``, ms) at a misfit level."""
    r = _region(summary, level)
    if what == "k":
        lo, hi = r["stiffness_nm_per_rad"]
        return (
            f"{_bound(lo, 1e-3, '.1f', '(grid edge)')}–{_bound(hi, 1e-3, '.1f', '(grid edge)')}"
            " kN·m/rad"
        )
    lo, hi = r["lag_s"]
    return f"{_bound(lo, 1e3, '.2f', '(grid edge)')}–{_bound(hi, 1e3, '.2f', '(grid edge)')} ms"


def _spread(bounds: list[float | None], mid: float) -> str:
    lo, hi = bounds
    if lo is None or hi is None:
        return "open at the grid's edge"
    return f"{100 * (lo / mid - 1):+.1f} % / {100 * (hi / mid - 1):+.1f} %"


def valley_sentence(summary: dict[str, Any]) -> str:
    """How tightly the published maxima pin down c/k and k: the valley's regions."""
    v = summary["fit_valley"]
    tight, loose = FIT_MISFIT_LEVELS[0], FIT_MISFIT_LEVELS[-1]
    r1 = _region(summary, tight)
    k0, lag0 = v["fit_stiffness_nm_per_rad"], v["fit_lag_s"]
    grid = v["grid"]
    nk, nl = len(grid["stiffness_nm_per_rad"]), len(grid["lag_s"])
    return (
        "The fit is not unique in k. Over k and c/k the misfit has one minimum at the bottom of a "
        f"long, narrow valley along c/k ≈ {1e3 * lag0:.2f} ms: within {pct(tight, 0)} misfit, "
        f"c/k lies in {region_text(summary, tight, 'lag')} "
        f"({_spread(r1['lag_s'], lag0)}) but k anywhere in "
        f"{region_text(summary, tight, 'k')} ({_spread(r1['stiffness_nm_per_rad'], k0)}); within "
        f"{pct(loose, 0)}, k spans {region_text(summary, loose, 'k')} and c/k "
        f"{region_text(summary, loose, 'lag')}. The fast variants II and III fix the damper's "
        "lag c/k (their error is mostly c/k times the joint speeds); only variant I's static sag "
        f"fixes k. The valley: {nk} × {nl} simulated points (k from "
        f"{1e-3 * grid['stiffness_nm_per_rad'][0]:.1f} to "
        f"{1e-3 * grid['stiffness_nm_per_rad'][-1]:.1f} kN·m/rad, c/k from "
        f"{1e3 * grid['lag_s'][0]:.2f} to {1e3 * grid['lag_s'][-1]:.2f} ms), each variant's "
        "relative difference interpolated by a bicubic spline in (ln k, c/k); direct runs at the "
        "regions' extreme points differ from the interpolated misfit by at most "
        f"{100 * v['interpolation_check_error']:.3f} percentage points."
    )


def _underdamped(pose: dict[str, Any]) -> list[dict[str, Any]]:
    return [m for m in pose["modes"] if not m["overdamped"]]


def modes_table(summary: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """The linearised modes at the path's start and end, printed and fitted drives."""
    header = ["drives", "pose", "mode (dominant joint)", "f_n [Hz]", "f_d [Hz]", "ζ"]
    rows = []
    for label, key in (("printed", "paper_modes"), ("fitted", "fit_modes")):
        for pose in summary[key]:
            for m in pose["modes"]:
                rows.append(
                    [
                        f"{label}: k = {sig(pose['stiffness_nm_per_rad'])}, "
                        f"c = {sig(pose['damping_nms_per_rad'])}",
                        pose["pose"],
                        m["joint"],
                        f"{m['f_n_hz']:.2f}",
                        "overdamped" if m["overdamped"] else f"{m['f_d_hz']:.2f}",
                        "1 (real λ)" if m["overdamped"] else f"{m['zeta']:.3f}",
                    ]
                )
    return header, rows


def _zeta_range(summary: dict[str, Any], key: str) -> tuple[float, float]:
    z = [m["zeta"] for pose in summary[key] for m in _underdamped(pose)]
    return min(z), max(z)


def _overdamped_joints(summary: dict[str, Any], key: str) -> list[str]:
    return sorted({m["joint"] for pose in summary[key] for m in pose["modes"] if m["overdamped"]})


def _joint_words(joints: list[str]) -> str:
    """``["θ3 (elbow)"]`` → ``elbow (θ3)``."""
    words = []
    for j in joints:
        symbol, name = j.split(" ", 1)
        words.append(f"{name.strip('()')} ({symbol})")
    return " and ".join(words)


def modes_sentence(summary: dict[str, Any]) -> str:
    """The fit's modes are nearly critically damped: the paper's ringing would vanish."""
    from agrosim.studies.valley import half_period_ratio

    lo, hi = _zeta_range(summary, "fit_modes")
    plo, phi = _zeta_range(summary, "paper_modes")
    over = _overdamped_joints(summary, "fit_modes")
    return (
        f"At the fitted values the arm's modes are nearly critically damped: ζ = {lo:.2f}–"
        f"{hi:.2f} at the path's start and end"
        + (f", the {_joint_words(over)} mode overdamped" if over else "")
        + f" (printed drives: ζ = {plo:.2f}–{phi:.2f}). A mode keeps e^(−πζ/√(1−ζ²)) of its "
        f"amplitude from one peak to the next of opposite sign: {pct(half_period_ratio(lo))} at "
        f"ζ = {lo:.2f}, against {pct(half_period_ratio(plo), 0)} at ζ = {plo:.2f}. So the damped "
        "oscillations at start and braking that the paper describes nearly vanish with the drives "
        "that reproduce its maxima: the fit matches the published numbers but not the paper's own "
        "description of the motion, a tension this hypothesis does not resolve."
    )


# --- The open choices ----------------------------------------------------------------------------


def effects_table(summary: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """Per switched choice and variant: the change of each maximum from the defaults [mm]."""
    header = [
        "switched to",
        "variant",
        *(f"Δ {AXIS_NAMES[q]} [mm]" for q in AXIS_NAMES),
        "largest |Δ|, any other choices [mm]",
    ]
    rows = []
    for e in summary["choice_effects"]:
        for v in VARIANTS:
            rows.append(
                [
                    f"`--{e['choice']} {e['value']}`",
                    v,
                    *(f"{1e3 * e['change_m'][v][q]:+.3f}" for q in AXIS_NAMES),
                    mm(e["largest_any_m"]) if v == VARIANTS[0] else "",
                ]
            )
    return header, rows


def _growth(maxima: dict[str, dict[str, float]], q: str) -> str:
    first, last = maxima[VARIANTS[0]][q], maxima[VARIANTS[-1]][q]
    path = " → ".join(mm(maxima[v][q], 2) for v in VARIANTS)
    return f"{AXIS_NAMES[q]} {path} mm ({_ratio(last, first)})"


def relative_damper_sentence(summary: dict[str, Any]) -> str:
    """How the error grows with speed under each damper reading, per axis and in ‖Δp‖."""
    e = _effect(summary, "damper")
    paper = [PAPER_MAX_DZ_M[v] for v in VARIANTS]
    return (
        f"With `{e['value']}` the error grows with speed much less than with `{e['default']}`, "
        f"but not on every axis alike, from {VARIANTS[0]} to {VARIANTS[-1]}: "
        + "; ".join(_growth(e["maxima_m"], q) for q in ("z", "y", "norm"))
        + f". With `{e['default']}`: "
        + "; ".join(_growth(e["default_maxima_m"], q) for q in ("z", "y", "norm"))
        + f". The paper: max |Δp_z| {' → '.join(mm(x, 2) for x in paper)} mm "
        f"({_ratio(paper[-1], paper[0])})."
    )


def largest_change_sentence(e: dict[str, Any], subject: str | None = None) -> str:
    """``--choice value`` (or ``subject``) changes the maxima by at most … (where)."""
    v, q = e["largest_at"]
    return (
        (subject or f"`--{e['choice']} {e['value']}`")
        + " changes the twelve maxima (x, y, z, ‖Δp‖ of each variant) "
        f"by at most {mm(e['largest_m'])} mm from the defaults ({AXIS_NAMES[q]} of variant {v}: "
        f"{mm(e['default_maxima_m'][v][q])} → {mm(e['maxima_m'][v][q])} mm), and by at most "
        f"{mm(e['largest_any_m'])} mm with any other choices"
    )


def choice_bullets(summary: dict[str, Any]) -> list[str]:
    """The README's modelling-choice bullets: each default, why, and what switching it does."""
    f = summary["factorial"]
    damper, profile = _effect(summary, "damper"), _effect(summary, "profile")
    branch, initial = _effect(summary, "branch"), _effect(summary, "initial")
    eqs = _effect(summary, "equations")
    return [
        f"**Damper reading `{damper['default']}`** (−c θ̇, link against ground): the "
        f"{f['leading_with_best_damper']} combinations closest to the paper (of "
        f"{f['combinations']}) all use it. "
        + relative_damper_sentence(summary)
        + f" `--damper {damper['value']}` takes it (c(θ̇_cmd − θ̇), the textbook Kelvin–Voigt "
        "element between drive and link).",
        f"**Speed profile `{profile['default']}`**: constant-acceleration ramps, the plain "
        f"reading of Table 1; with every other choice at its default it is "
        f"{pct(profile['default_worst_rel'])} off the paper in its worst variant, sin² ramps "
        f"(`--profile {profile['value']}`) {pct(profile['worst_rel'])}.",
        f"**IK branch `{branch['default']}`**: the printed `+` in eq. (8); "
        + largest_change_sentence(branch)
        + ".",
        f"**Initial state `{initial['default']}`**: at rest in static equilibrium under gravity; "
        + largest_change_sentence(
            initial, f"starting undeflected (θ = θ_cmd, `--initial {initial['value']}`)"
        )
        + ".",
        f"**Equations `{eqs['default']}`**: the verified derivation; "
        + largest_change_sentence(eqs)
        + ".",
    ]


# --- The fit's paragraph in the README -----------------------------------------------------------


def readme_findings(summary: dict[str, Any]) -> str:
    """The README's paragraph under the headline table."""
    k, c, worst = _fit_values(summary)
    paper = summary["paper_drives"]
    tight, loose = FIT_MISFIT_LEVELS[0], FIT_MISFIT_LEVELS[-1]
    lo, hi = _zeta_range(summary, "fit_modes")
    over = _overdamped_joints(summary, "fit_modes")
    claims = "; ".join(f"“{c['claim']}”: {c['verdict']}" for c in summary["claims"])
    return (
        "Max |Δp| over the motion, project defaults, printed by `agrosim reproduce`. "
        + reproduction_sentence(summary)
        + f" As a labelled hypothesis, a fit of the drives gives all three within {pct(worst)} "
        f"with k ≈ {sig(k)} N·m/rad and c ≈ {sig(c)} N·m·s/rad instead of the printed "
        f"{sig(paper['stiffness_nm_per_rad'])} and {sig(paper['damping_nms_per_rad'])} "
        f"(closest scenario choices, `{summary['fit']['choice']['equations']}` equations). The "
        f"data pin down only the damper's lag c/k = {1e3 * c / k:.1f} ms "
        f"({region_text(summary, tight, 'lag')} within {pct(tight, 0)} misfit); k may lie "
        f"anywhere in {region_text(summary, tight, 'k')} at {pct(tight, 0)} misfit and "
        f"{region_text(summary, loose, 'k')} at {pct(loose, 0)}. And at the fitted values the "
        f"arm's modes are nearly critically damped (ζ = {lo:.2f}–{hi:.2f}"
        + (f", the {_joint_words(over)} mode overdamped" if over else "")
        + "), so the ringing after start and braking that the paper describes nearly vanishes. "
        f"The paper's claims: {claims}. The full report: `results/report.html`."
    )


# --- Beyond the paper ----------------------------------------------------------------------------


def joint_speed_sentence(summary: dict[str, Any]) -> str:
    """Where along v_max a joint first exceeds 2π rad/s, and how that was found."""
    s = summary["joint_speed_threshold"]
    ratio = choices.AMAX_PER_VMAX_PER_S
    if s is None:
        top = choices.FRONTIER_SEARCH_VMAX_MPS[1]
        return f"No joint exceeds {JOINT_SPEED_LIMIT_RAD_S:.4g} rad/s up to v_max = {top:g} m/s."
    return (
        f"From v_max = {s['above_mps']:.4f} m/s on (a_max = {ratio:g} s⁻¹ · v_max, Table 1's "
        f"path; {s['below_mps']:.4f} m/s passes) the path asks joint {s['joint']} for more "
        f"than the paper's 2π = {JOINT_SPEED_LIMIT_RAD_S:.4f} rad/s, first at "
        f"t = {s['time_s']:.3f} s. This is the edge of the very check `agrosim simulate` warns "
        "with and `--strict` refuses with (|θ̇| > 2π rad/s at any of its samples along the "
        f"path), bisected to {choices.JOINT_SPEED_THRESHOLD_TOL_MPS:g} m/s."
    )


def _robust(summary: dict[str, Any], comp: str, variant: str = "III") -> dict[str, float]:
    return {
        r["perturbation"]: r["max_norm_error_m"]
        for r in summary["robustness"]
        if r["compensation"] == comp and r["variant"] == variant
    }


def remedies_sentence(summary: dict[str, Any]) -> str:
    """The README's words under the remedies table."""
    none, ff, fb = (_robust(summary, c) for c in ("none", "feedforward", "feedback"))
    stiff = [p for p in ff if p.startswith("stiffness")]
    ff_stiff = [ff[p] for p in stiff]
    tol = f"{1e3 * TOLERANCES_M[0]:g}mm"
    err = summary["frontier_with_model_error_mps"]
    error = FRONTIER_MODEL_ERROR.removeprefix("stiffness ")
    return (
        f"The feedforward takes variant III from {length(none['nominal'])} to "
        f"{length(ff['nominal'])} in the nominal model, but an error of "
        f"{' or '.join(p.removeprefix('stiffness ') for p in stiff)} in the controller's drive "
        f"stiffness costs it {length_range(min(ff_stiff), max(ff_stiff))}; the link-side "
        f"feedback keeps every case of variant III at or below {length(max(fb.values()))}. "
        "Static compensation only removes the sag (it matters at slow speeds). With the "
        f"controller's drive stiffness off by {error}, the {tol.replace('mm', ' mm')} frontier is "
        f"{_speed(err[f'feedforward@{tol}'])} for the feedforward and "
        f"{_speed(err[f'feedback@{tol}'])} with feedback. "
        + joint_speed_sentence(summary)
        + f" The report has the frontier for {', '.join(f'{1e3 * t:g}' for t in TOLERANCES_M)} "
        f"mm, all {len(VARIANTS)} variants, and the plots."
    )


def _speed(v: float | None) -> str:
    lo, hi = choices.FRONTIER_SEARCH_VMAX_MPS
    if v is None:
        return f"not even {lo:g} m/s"
    if v == float("inf"):
        return f"beyond {hi:g} m/s (the search's end)"
    return f"{v:.2g} m/s"


# --- The audit -----------------------------------------------------------------------------------


def audit_sentence(summary: dict[str, Any]) -> str:
    """Three-way agreement of the dynamics, and what the printed equations change."""
    a = summary["audit"]
    gaps = {r["variant"]: r["max_pointwise_gap_m"] for r in a["consequence"]}
    v = max(gaps, key=lambda n: max(gaps[n]))
    axis = "xyz"[max(range(3), key=lambda i: gaps[v][i])]
    return (
        f"MuJoCo's and the analytic model's M, G and h agree with Pinocchio's to "
        f"{a['three_way_max_rel']:.1e} relative over {a['three_way_samples']} states. The printed "
        f"equations change variant {v}'s error time series by up to {mm(max(gaps[v]), 1)} mm "
        f"(Δp_{axis}). agrosim's analytic engine uses the corrected equations; `--equations "
        "printed` runs the printed ones."
    )

"""The report's real-drive section, and its README table, from the reproduction's summary.

Every number comes from ``summary.json``
(:meth:`~agrosim.studies.reproduction.Reproduction.summary`) or :mod:`agrosim.choices`; none is
typed into prose.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from agrosim import choices
from agrosim.choices import COMPENSATION, TOLERANCES_M
from agrosim.outputs.document import Report

LABELS = {
    "rotor_inertia_kgm2": ("B", "kg·m²"),
    "stiffness_nm_per_rad": ("k", "N·m/rad"),
    "transmission_damping_nms_per_rad": ("c_t", "N·m·s/rad"),
    "bearing_damping_nms_per_rad": ("c_b", "N·m·s/rad"),
    "motor_kp_nm_per_rad": ("K_p", "N·m/rad"),
    "motor_kd_nms_per_rad": ("K_d", "N·m·s/rad"),
    "torque_limit_nm": ("τ_max", "N·m"),
    "speed_limit_rad_per_s": ("speed limit", "rad/s"),
}
"""Symbol and unit of each drive-file key, for the report."""

REASON_TEXT = {
    "error": "error",
    "torque": "torque limit",
    "speed": "motor speed limit",
    "search range": "no limit in range",
}
"""How a frontier's reason reads in a table (:data:`agrosim.studies.robustness.REASONS`)."""


def _mm(x: float) -> str:
    return f"{1e3 * x:.3f}"


def _joints(values: list[float], fmt: str = "{:.0f}") -> str:
    return " / ".join(fmt.format(v) for v in values)


def frontier_cell(v: float | None, reason: str, search: tuple[float, float]) -> str:
    """A frontier limit with the reason it stops, e.g. ``4.55 m/s (torque limit)``."""
    lo, hi = search
    why = REASON_TEXT[reason]
    if v is None:
        return f"not even at {lo:g} m/s ({why})"
    if v == float("inf"):
        return f"> {hi:g} m/s (searched up to {hi:g}; {why})"
    return f"{v:.3g} m/s ({why})"


def _cells(rows: list[dict[str, Any]], variant: str) -> dict[tuple[str, str], float]:
    return {
        (r["compensation"], r["perturbation"]): r["max_norm_error_m"]
        for r in rows
        if r["variant"] == variant
    }


def readme_table(summary: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """README table: variant III and the 1 mm frontier per remedy, paper drive beside a real one."""
    real = summary["real_drive"]
    paper = _cells(summary["robustness"], "III")
    paper_same = _cells(real["paper_robustness"], "III")
    mine = _cells(real["robustness"], "III")
    perts = list(dict.fromkeys(r["perturbation"] for r in real["robustness"]))
    tol = f"{1e3 * TOLERANCES_M[0]:g}mm"
    paper_search = choices.FRONTIER_SEARCH_VMAX_MPS
    real_search = choices.REAL_FRONTIER_SEARCH_VMAX_MPS
    rows = []
    for comp in COMPENSATION.values:
        worst = max(perts[1:], key=lambda p: mine[(comp, p)])
        key = f"{comp}@{tol}"
        rows.append(
            [
                f"`{comp}`",
                _mm(paper[(comp, "nominal")]),
                _mm(paper_same[(comp, "nominal")]),
                _mm(mine[(comp, "nominal")]),
                f"{_mm(mine[(comp, worst)])} ({worst})",
                frontier_cell(
                    summary["frontier_mps"][key], summary["frontier_reasons"][key], paper_search
                ),
                frontier_cell(
                    real["frontier_mps"][key], real["frontier_reasons"][key], real_search
                ),
            ]
        )
    profile = real["profile"]
    return [
        "remedy",
        "III, paper drive, trapezoid [mm]",
        f"III, paper drive, relative damper, {profile} [mm]",
        f"III, real drive, {profile} [mm]",
        "III, real drive, worst model error [mm]",
        f"v_max within {TOLERANCES_M[0] * 1e3:g} mm, paper drive",
        f"v_max within {TOLERANCES_M[0] * 1e3:g} mm, real drive",
    ], rows


def real_drive_section(summary: dict[str, Any], folder: Path) -> Report:
    """The report's section on the real drive (its figures are already in ``folder``)."""
    real = summary["real_drive"]
    d = real["drive"]
    profile = real["profile"]
    rep = Report("")
    rep.heading("Real drives: a two-inertia drive beside the paper's ideal one")
    rep.paragraph(
        "The paper's drive puts any commanded angle at the spring's end at once, with unlimited "
        "torque. A real joint has a rotor of inertia B behind its gear, a motor position loop of "
        "finite stiffness and a torque limit: per joint M(q) q̈ + h + G = τ_s − c_b q̇, "
        "B θ̈ = τ_m − τ_s, τ_s = k(θ − q) + c_t(θ̇ − q̇), "
        "τ_m = clip(K_p(θ_cmd − θ) + K_d(θ̇_cmd − θ̇) + τ_ff, ±τ_max) (Spong 1987; De Luca & Book "
        "2008), in MuJoCo with its own elements (rotor hinges with armature, fixed tendons, "
        "clamped position actuators) and as the analytic model with its clip switches located. "
        "The drive here: "
        + ", ".join(f"{sym} {_joints(d[k], '{:.6g}')} {unit}" for k, (sym, unit) in LABELS.items())
        + " per joint (the file's comments source every number). Its remedies and frontier use the "
        f"`{profile}` profile (j_max = a_max / {choices.JERK_TIME_S:g} s): the exact feedforward "
        "of an elastic joint needs the reference's jerk, and its fourth derivative when c_t = 0."
    )
    rep.table(
        [
            "variant",
            "max ‖Δp‖ [mm]",
            "peak |τ_m| per joint [N·m]",
            "τ_max [N·m]",
            "clip active [% of motion]",
            "peak motor speed [rad/s]",
            "speed limit [rad/s]",
        ],
        [
            [
                r["variant"],
                _mm(r["max_norm_error_m"]),
                _joints(r["peak_motor_torque_nm"], "{:.1f}"),
                _joints(r["torque_limit_nm"], "{:.6g}"),
                _joints([100 * x for x in r["saturated_fraction"]], "{:.1f}"),
                _joints(r["peak_motor_speed_radps"], "{:.3f}"),
                _joints(r["speed_limit_rad_per_s"], "{:.4g}"),
            ]
            for r in real["report"]
        ],
    )
    rep.paragraph(
        "Table 1's variants on the real drive, trapezoid, no compensation (batched engine); the "
        "speed limit is checked, not enforced."
    )
    rep.heading("The paper's drive is the real drive's limit")
    limit = real["limit"]
    last = {r["reading"]: r for r in limit}
    rep.paragraph(
        "With K_p = s·K_p0 and B = B0/s (K_d fixed: the motor loop's damping ratio stays 1), "
        "c_t = 0, c_b = c for the `absolute` reading and c_t = c, c_b = 0 for the `relative` "
        "one, the largest gap between the two drives' Δp(t) on variant III shrinks like the "
        "series compliance 1/K_p: gap·K_p tends to "
        + " and ".join(f"{r['gap_times_kp']:.1f} m·N·m/rad ({k})" for k, r in last.items())
        + "."
    )
    rep.table(
        ["reading", "s", "K_p [N·m/rad]", "B [kg·m²]", "step [ms]", "gap [mm]", "gap·K_p"],
        [
            [
                r["reading"],
                f"{r['scale']:g}",
                f"{r['motor_kp_nm_per_rad']:.4g}",
                f"{r['rotor_inertia_kgm2']:.4g}",
                f"{1e3 * r['timestep_s']:.3g}",
                f"{1e3 * r['gap_m']:.5f}",
                f"{r['gap_times_kp']:.1f}",
            ]
            for r in limit
        ],
    )
    rep.figure(folder / "limit_gap.png", "Gap to the paper's drive against the motor loop's K_p")
    rep.heading("Remedies on the real drive")
    robust = real["robustness"]
    perts = list(dict.fromkeys(r["perturbation"] for r in robust))
    cell = {(r["compensation"], r["perturbation"], r["variant"]): r for r in robust}
    variants = list(dict.fromkeys(r["variant"] for r in robust))
    rep.table(
        ["compensation", "variant", *perts],
        [
            [comp, v, *(f"{1e3 * cell[(comp, p, v)]['max_norm_error_m']:.4f}" for p in perts)]
            for comp in COMPENSATION.values
            for v in variants
        ],
    )
    rep.paragraph(
        "Max ‖Δp‖ over the motion [mm], real drive, `" + profile + "` profile. `feedback` is "
        f"link-side feedback on the motor command, θ_cmd = θ_ff + {choices.FEEDBACK_GAIN:g} "
        "(q_ref − q), closed exactly by the analytic engines (MuJoCo's actuators cannot: their "
        "force acts along their own transmission)."
    )
    rep.table(*readme_table(summary))
    rep.paragraph(
        "The paper drive's columns: its own study above (trapezoid, `absolute` damper) and the "
        f"drive the preset reduces to — the `relative` reading, c as the transmission's damping — "
        f"on the real drive's `{profile}` profile. The paper's ideal drive has no torque or speed "
        "limit, so its feedforward frontiers do not stop in the searched range (from v_max ≈ "
        f"{summary['joint_speed_limit_vmax_mps']:.3g} m/s the path does ask a joint for more "
        f"than {choices.JOINT_SPEED_LIMIT_RAD_S:.4g} rad/s); the real drive's stop where the "
        "reason says."
    )
    rep.heading("Feedforward and saturation")
    rep.table(
        ["torque limit", "τ_max [N·m]", "max ‖Δp‖ [mm]", "clip active [% of motion]", "peak |τ_m|"],
        [
            [
                r["limit"],
                _joints(r["torque_limit_nm"], "{:.6g}"),
                f"{1e3 * r['max_norm_error_m']:.6f}",
                _joints([100 * x for x in r["saturated_fraction"]], "{:.1f}"),
                _joints(r["peak_motor_torque_nm"], "{:.1f}"),
            ]
            for r in real["feedforward"]
        ],
    )
    rep.paragraph(
        "The nominal feedforward on variant III: within the drive's limit the link follows the "
        "reference (what remains is numerics); once a motor clips, the commanded torque is not "
        "delivered and the link falls behind by centimetres."
    )
    rep.heading("Speed–accuracy frontier with real limits")
    rep.table(
        [
            "compensation",
            *(f"{1e3 * t:g} mm, paper drive" for t in TOLERANCES_M),
            *(f"{1e3 * t:g} mm, real drive" for t in TOLERANCES_M),
        ],
        [
            [
                comp,
                *(
                    frontier_cell(
                        summary["frontier_mps"][f"{comp}@{1e3 * t:g}mm"],
                        summary["frontier_reasons"][f"{comp}@{1e3 * t:g}mm"],
                        choices.FRONTIER_SEARCH_VMAX_MPS,
                    )
                    for t in TOLERANCES_M
                ),
                *(
                    frontier_cell(
                        real["frontier_mps"][f"{comp}@{1e3 * t:g}mm"],
                        real["frontier_reasons"][f"{comp}@{1e3 * t:g}mm"],
                        choices.REAL_FRONTIER_SEARCH_VMAX_MPS,
                    )
                    for t in TOLERANCES_M
                ),
            ]
            for comp in COMPENSATION.values
        ],
    )
    rep.paragraph(
        "Largest v_max (a_max = 5 s⁻¹ · v_max) whose max ‖Δp‖ stays within the tolerance and, "
        "for the real drive, whose motor speeds stay within their limit, with the torque limit "
        "in force; the reason says what ends the frontier: `error` (the motors within their "
        "limits), `torque limit` (a motor clips), `motor speed limit`, or no limit in the "
        "searched range."
    )
    rep.figure(folder / "frontier_real_drive.png", "Max ‖Δp‖ against v_max, real drive")
    rep.heading("Physics and numerics")
    num = real["numerics"]
    ff = {
        name: max(
            r["max_norm_error_m"]
            for r in rows
            if r["perturbation"] == "nominal" and r["compensation"] in ("feedforward", "feedback")
        )
        for name, rows in (("paper", summary["robustness"]), ("real", robust))
    }
    rep.paragraph(
        "Every remedy figure above is physics up to the batched engine's own error, estimated by "
        "halving its step (Richardson; the scheme is fourth-order at the profile's breakpoints "
        "and the clip's switches): at most "
        f"{num['paper_drive']['max_m']:.2g} m over the paper drive's {num['paper_drive']['cells']} "
        f"figures and {num['real_drive']['max_m']:.2g} m over the real drive's "
        f"{num['real_drive']['cells']}. The nominal feedforward and feedback residuals "
        f"({ff['paper']:.2g} m and {ff['real']:.2g} m at most) are numerics entirely: the exact "
        "inversion makes the link follow the reference."
    )
    rep.paragraph(
        f"The real-drive part of this study took {real['elapsed_s']:.1f} s (batched engine)."
    )
    return rep


def readme_block(summary: dict[str, Any]) -> str:
    """The README's real-drive block: the side-by-side table and the limit, from ``summary``."""
    real = summary["real_drive"]
    rep = Report("")
    rep.table(*readme_table(summary))
    table = "\n".join(rep.markdown().splitlines()[2:]).strip()
    last = {r["reading"]: r for r in real["limit"]}
    first = {r["reading"]: r for r in reversed(real["limit"])}
    limit = "; ".join(
        f"{k}: {1e3 * first[k]['gap_m']:.3f} mm at K_p = {first[k]['motor_kp_nm_per_rad']:.4g} "
        f"N·m/rad, {1e3 * last[k]['gap_m']:.4f} mm at {last[k]['motor_kp_nm_per_rad']:.4g} "
        f"(gap·K_p → {last[k]['gap_times_kp']:.1f} m·N·m/rad)"
        for k in last
    )
    num = real["numerics"]
    return (
        f"{table}\n\n"
        f"The gap to the paper's drive on variant III shrinks like 1/K_p — {limit}. Numerics "
        f"(step halving) is at most {num['paper_drive']['max_m']:.2g} m of any paper-drive "
        f"figure and {num['real_drive']['max_m']:.2g} m of any real-drive one; the rest is "
        "physics."
    )

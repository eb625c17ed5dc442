"""The report's sections on the ring after braking and on input shaping.

Every number comes from the study (:class:`~agrosim.studies.reproduction.Reproduction`,
:class:`~agrosim.studies.shaping.ShapingStudy`) or from :mod:`agrosim.choices`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from agrosim.choices import SETTLE_BAND_M, SHAPER_POSE
from agrosim.outputs.document import Report
from agrosim.physics.modes import shape_summary
from agrosim.studies.reproduction import Reproduction
from agrosim.studies.shaping import FEEDFORWARD, ShapedRun, ShapingStudy

ROBUSTNESS_FIGURE = "shaping_robustness.png"
"""File name of the robustness figure."""


def _mm(x: float) -> str:
    return f"{1e3 * x:.3f}"


def _v(x: float) -> str:
    return "—" if math.isnan(x) else f"{x:.4f}"


def _pct(x: float) -> str:
    return f"{100 * x:+.1f} %"


def ring_section(study: Reproduction) -> Report:
    """The ring after braking: fitted modes beside the linearised ones."""
    rep = Report("")
    ring = study.ring
    r = study.runs_mujoco["III"]
    rep.heading("The ring after braking, measured")
    rep.paragraph(
        f"Variant III on MuJoCo: Δp after the motion (t ≥ T = {r.duration_s:.4g} s, command "
        f"held), x, y and z fitted together by {len(ring.fit.modes)} damped sinusoids that share "
        "their poles (matrix-pencil start, variable projection; `agrosim.studies.ringing`; "
        f"relative residual {ring.fit.relative_residual:.1e}), beside the arm's linearised modes "
        "at rest with the last command held — the quadratic eigenvalue problem of M(q*), the "
        "drives' k and c and gravity's ∂G/∂q (`agrosim.physics.modes`, checked against MuJoCo's "
        "`mjd_transitionFD` in the tests). The dominant mode is `ringing_hz`, "
        "`ringing_damping_ratio` in summary.json, the next `ringing_second_hz`."
    )
    rows = []
    for m in ring.by_amplitude:
        lin = ring.nearest_linear(m)
        rows.append(
            [
                f"{m.frequency_hz:.4f}",
                f"{m.decay_per_s:.3f}",
                f"{m.zeta:.4f}",
                ", ".join(_mm(a) for a in m.amplitude),
                _mm(m.amplitude_norm),
                f"{lin.f_d_hz:.4f}",
                f"{lin.zeta:.4f}",
                f"{lin.f_n_hz:.4f}",
                f"{abs(m.frequency_hz - lin.f_d_hz) / lin.f_d_hz:.1e}",
                f"{abs(m.zeta - lin.zeta) / lin.zeta:.1e}",
            ]
        )
    rep.table(
        [
            "fitted f_d [Hz]",
            "decay σ [1/s]",
            "ζ",
            "amplitude at T, x, y, z [mm]",
            "‖amplitude‖ [mm]",
            "linearised f_d [Hz]",
            "linearised ζ",
            "linearised f_n [Hz]",
            "gap f_d",
            "gap ζ",
        ],
        rows,
    )
    return rep


def _settled(r: ShapedRun) -> str:
    return f"{r.settled_s:.3f}" if r.settled_s > 0 else "always within"


def _impulses(r: ShapedRun, study: ShapingStudy) -> str:
    return f"{r.delay_s:.4f} s = {r.delay_s * study.modes[0].f_d_hz:.3f} T_d"


def shaping_section(study: Reproduction, folder: Path) -> Report:
    """Input shaping: theory against measurement, the schedule, robustness, the combination."""
    sh = study.shaping
    rep = Report("")
    m1, m2, m3 = sh.modes[:3]
    none = sh.nominal[0]
    low = sh.path.table.f_n_hz[:, 0] if sh.path is not None else np.array([m1.f_n_hz])
    rep.heading("Beyond the paper: input shaping scheduled on the arm's modes")
    rep.paragraph(
        "An input shaper convolves the command with a few impulses timed on the arm's modes, "
        "so that the vibrations they excite cancel (Singer & Seering 1990: ZV, ZVD; Singhose, "
        "Seering & Singer 1994: EI with V_tol = "
        f"{sh.v_tol:g}; `zv2`, `zvd2`: one factor per each of the two lowest modes, convolved). "
        "It needs only the modes' frequencies and damping, no model inversion. agrosim shapes "
        "the path's time law, s_sh(t) = Σ A_i s(t − t_i): P stays on the commanded line, the "
        "motion lasts the shaper's delay longer, and every compensation's drive command follows "
        "the shaped motion (`--compensation shaped:KIND`, or `COMP+shaped:KIND` on top of "
        "another). **Schedule:** the impulses are designed on the linearised modes of the "
        "controller's model at the segment's end pose, where the arm rings after braking "
        f"(`--shaper-pose`: {', '.join(SHAPER_POSE.values)}). Along Table 1's path ({low.size} "
        f"poses) the lowest mode runs from {low.min():.3f} to {low.max():.3f} Hz, "
        + ("lowest at the end" if int(np.argmin(low)) == low.size - 1 else "not lowest at the end")
        + "; at the end pose the modes are "
        + "; ".join(
            f"{m.f_n_hz:.3f} Hz (ζ = {m.zeta:.3f}, shape {shape_summary(m)})" for m in (m1, m2, m3)
        )
        + "."
    )
    rep.paragraph(
        f"Variant {sh.variant}, batched analytic engine, {sh.runs} runs in {sh.elapsed_s:.2f} s. "
        "Residual vibration after braking: each mode's ring amplitude at the end of the run's "
        "own motion (the tail projected on the poles fitted to the unshaped ring) over the "
        "unshaped run's — what Singer & Seering's V predicts, evaluated at the arm's true "
        "end-pose modes (theory / measured). The ring is max ‖Δp − c0‖ over the tail (c0: the "
        f"rest offset, the static sag); settled: the last time it exceeds "
        f"{1e3 * SETTLE_BAND_M:g} mm. max ‖Δp‖ in motion is against the shaped command."
    )
    rows = [
        [
            f"`{r.label}`",
            _impulses(r, sh),
            *(f"{_v(t)} / {m:.4f}" for t, m in zip(r.theory, r.measured, strict=True)),
            f"{_mm(r.ring_m)} ({r.ring_ratio:.3f})",
            _mm(r.max_motion_m),
            _settled(r),
        ]
        for r in sh.nominal
    ]
    rep.table(
        [
            "shaper",
            "delay",
            f"V mode 1 ({m1.f_d_hz:.2f} Hz), theory / measured",
            f"V mode 2 ({m2.f_d_hz:.2f} Hz)",
            f"V mode 3 ({m3.f_d_hz:.2f} Hz)",
            "ring after braking [mm] (ratio)",
            "max ‖Δp‖ in motion [mm]",
            "settled at [s]",
        ],
        rows,
    )
    best = min(sh.nominal[1:], key=lambda r: r.ring_m)
    zvd = next(r for r in sh.nominal if r.label.endswith(":zvd"))
    gaps = [abs(r.theory[j] - r.measured[j]) for r in sh.nominal[1:] for j in (1, 2)]
    gap1 = max(abs(r.theory[0] - r.measured[0]) for r in sh.nominal[1:])
    floor = [r.measured[0] for r in sh.nominal[1:] if r.theory[0] < 1e-9]
    motion = [r.max_motion_m for r in sh.nominal[1:]]
    rep.paragraph(
        f"Measured and theory agree to within {max(gaps):.4f} on modes 2 and 3 and "
        f"{gap1:.4f} on mode 1: `{zvd.label}` "
        f"takes the ring from {_mm(none.ring_m)} to {_mm(zvd.ring_m)} mm and the arm is within "
        f"{1e3 * SETTLE_BAND_M:g} mm of rest at {zvd.settled_s:.3f} s instead of "
        f"{none.settled_s:.3f} s, though its motion lasts {zvd.delay_s:.3f} s longer; "
        f"`{best.label}` leaves {_mm(best.ring_m)} mm. Where theory cancels mode 1 exactly, "
        f"{min(floor):.4f} … {max(floor):.4f} of it is measured: the arm's lowest mode changes "
        "during braking, so the braking excites a slowly varying system, not the frozen end "
        "pose. During the motion the error is mostly the damper's lag c θ̇/k, set by the speed, "
        f"not by the timing: the shapers take max ‖Δp‖ from {_mm(none.max_motion_m)} mm only to "
        f"{_mm(min(motion))} … {_mm(max(motion))} mm."
    )
    rep.paragraph(
        "Schedule alternatives: the same shapers designed on the modes at the middle of braking "
        "or at the start pose (V of the true end-pose mode 1, theory / measured; ring ratio)."
    )
    rows = []
    for pose, runs in (("end", sh.nominal[1:]), *sh.schedule.items()):
        for r in runs:
            rows.append(
                [
                    pose,
                    f"`{r.label}`",
                    f"{r.design_error:+.2%}",
                    f"{_v(r.theory[0])} / {r.measured[0]:.4f}",
                    f"{r.ring_ratio:.4f}",
                ]
            )
    rep.table(["designed at", "shaper", "design f vs true mode 1", "V mode 1", "ring ratio"], rows)
    rep.heading("Shaping against a wrong model: robustness")
    rep.figure(
        folder / ROBUSTNESS_FIGURE,
        "Residual vibration after braking against the controller's frequency error: "
        "theory (lines) and measured (markers) for each shaper, measured for the feedforward",
    )
    rep.paragraph(
        "The controller's frequency error δ is realised the same way for every remedy: its "
        "drive stiffness is (1 + δ)² k (a frequency scales as √k). A shaper is then designed "
        "for a lowest mode (1 + δ) times the true one (to within gravity's small share of the "
        "stiffness); the feedforward inverts a drive (1 + δ)² too stiff. Cells: V of mode 1 "
        "measured (theory), then the ring ratio; the last row is the delay each adds."
    )
    names = list(sh.robustness)
    header = ["δ", *(f"`{n}`" if n == FEEDFORWARD else f"`{n}` V₁ (th.)" for n in names)]
    rows = []
    for i, d in enumerate(sh.errors):
        row = [_pct(d)]
        for n in names:
            r = sh.robustness[n][i]
            th = "" if math.isnan(r.theory[0]) else f" ({r.theory[0]:.4f})"
            row.append(f"{r.measured[0]:.4f}{th}; {r.ring_ratio:.4f}")
        rows.append(row)
    nominal_i = sh.errors.index(0.0) if 0.0 in sh.errors else 0
    rows.append(
        ["delay [s], δ = 0", *(f"{sh.robustness[n][nominal_i].delay_s:.4f}" for n in names)]
    )
    rep.table(header, rows)
    band_rows = [
        [
            f"`{k}`",
            f"{_pct(lo0)} … {_pct(hi0)}",
            f"{_pct(lo)} … {_pct(hi)}",
            f"{_pct(1 / (1 + hi) - 1)} … {_pct(1 / (1 + lo) - 1)}",
        ]
        for k, (lo0, hi0, lo, hi) in sh.bands.items()
    ]
    rep.paragraph(
        f"Theory: the frequency errors a single-mode shaper tolerates for V ≤ {sh.v_tol:g} — of "
        "the mode against the design (the literature's normalised frequency), undamped and at "
        f"the end pose's ζ = {m1.zeta:.3f}, and the same band as a controller error δ "
        "(1 + ε = 1/(1 + δ), the design's ζ held)."
    )
    rep.table(
        [
            "shaper",
            "mode error, ζ = 0",
            f"mode error, ζ = {m1.zeta:.3f}",
            "controller error δ",
        ],
        band_rows,
    )
    ff = sh.robustness.get(FEEDFORWARD)
    if ff is not None:
        worst10 = max(r.ring_ratio for r, d in zip(ff, sh.errors, strict=True) if abs(d) <= 0.1)
        rep.paragraph(
            "The feedforward adds no delay and, with the right model, leaves no ring (its "
            f"nominal {ff[nominal_i].ring_ratio:.4f} is the batched engine's "
            "numerical floor: its fixed step crosses the command's jumps at the profile's "
            "corners); but its ring grows in proportion to the model error, to "
            f"{worst10:.3f} of the unshaped ring within ±10 %."
        )
    rep.heading("Shaping on top of the feedforward, the controller's stiffness wrong")
    comb = sh.combination
    ff_nominal = ff[nominal_i] if ff is not None else None
    wrong = f"{1 + sh.combination_error:g} k"
    table: list[tuple[str, ShapedRun]] = [("k (right)", ff_nominal)] if ff_nominal else []
    table += [(wrong, run) for run in comb]
    rows = [
        [
            f"`{run.label}`",
            model,
            f"{run.delay_s:.4f}",
            _mm(run.max_motion_m),
            _mm(run.ring_m),
            _settled(run),
        ]
        for model, run in table
    ]
    rep.paragraph(
        f"The feedforward with the controller's drive stiffness {_pct(sh.combination_error)} "
        "(the first row: the right model), alone and with each shaper designed on that same "
        "wrong model."
    )
    rep.table(
        [
            "remedy",
            "controller's stiffness",
            "delay [s]",
            "max ‖Δp‖ in motion [mm]",
            "ring after braking [mm]",
            "settled at [s]",
        ],
        rows,
    )
    alone = comb[0]
    shaped = min(comb[1:], key=lambda r: r.max_motion_m)
    lost = alone.max_motion_m - (ff_nominal.max_motion_m if ff_nominal is not None else 0.0)
    regained = alone.max_motion_m - shaped.max_motion_m
    rep.paragraph(
        f"**Shaping does not recover the feedforward's lost millimetres during the motion**: the "
        f"stiffness error costs {_mm(lost)} mm, the best shaper (`{shaped.label}`) wins back "
        f"{_mm(regained)} mm ({regained / lost:.0%}) — the loss is mostly quasi-static, the "
        "drive deflection computed with the wrong k, which no impulse timing removes. After "
        f"braking it does what it is for: the ring drops from {_mm(alone.ring_m)} to "
        f"{_mm(min(r.ring_m for r in comb[1:]))} mm."
        if regained < 0.5 * lost
        else f"Shaping recovers {_mm(regained)} of the {_mm(lost)} mm the stiffness error costs "
        f"the feedforward during the motion (`{shaped.label}`), and the ring after braking drops "
        f"from {_mm(alone.ring_m)} to {_mm(min(r.ring_m for r in comb[1:]))} mm."
    )
    return rep


def shaping_table(summary: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """README table: variant III after braking per shaper, the feedforward, and their combination.

    Built from ``summary.json``'s ``shaping`` (:meth:`~agrosim.studies.shaping.ShapingStudy.
    summary`).
    """
    sh = summary["shaping"]
    errors = sh["controller_frequency_errors"]
    lo, hi = errors.index(-0.2), errors.index(0.2)
    scale = 1 + sh["combination_stiffness_error"]

    def row(r: dict[str, Any], model: str, name: str | None) -> list[str]:
        runs = sh["robustness"].get(name) if name else None
        v = f"{runs[lo]['measured'][0]:.3f} / {runs[hi]['measured'][0]:.3f}" if runs else "—"
        settled = f"{r['settled_s']:.3f}" if r["settled_s"] > 0 else "always within"
        return [
            f"`{r['label']}`",
            model,
            f"{r['delay_s']:.3f}",
            f"{1e3 * r['max_motion_m']:.3f}",
            f"{1e3 * r['ring_m']:.3f}",
            settled,
            v,
        ]

    nominal = sh["nominal"]
    body = [row(nominal[0], "—", None)]
    body += [row(r, "right", r["label"].split(":")[-1]) for r in nominal[1:]]
    ff = sh["robustness"][FEEDFORWARD][errors.index(0.0)]
    body.append(row(ff, "right", FEEDFORWARD))
    body += [row(r, f"k × {scale:g}", None) for r in sh["combination"]]
    header = [
        "remedy",
        "controller's model",
        "delay [s]",
        "max ‖Δp‖ in motion [mm]",
        "ring after braking [mm]",
        f"within {1e3 * SETTLE_BAND_M:g} mm of rest from [s]",
        "mode-1 V, controller's f −20 % / +20 %",
    ]
    return header, body

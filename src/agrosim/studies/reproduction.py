"""``agrosim reproduce``: the paper's study end to end, as numbers a report can be written from.

Runs the three Table 1 variants on MuJoCo and the analytic model, the Pinocchio audit, the
factorial over the open modelling choices and a fit of the drives, judges each of the paper's
claims (the ring after braking fitted by damped sinusoids, beside the linearised modes),
measures the compensations beyond the paper (robustness and the speed–accuracy frontier) and
input shaping (:mod:`agrosim.studies.shaping`), and answers them again for a real drive — a
two-inertia drive with its torque and speed limits — beside the paper's ideal one, with the
paper's drive shown as its limit. :mod:`agrosim.outputs.reproduction_report` writes the report
from the result.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from agrosim import choices
from agrosim.choices import (
    DEFAULT_COMPENSATION,
    FRONTIER_MODEL_ERROR,
    MODELLING_CHOICES,
    PAPER_MAX_DZ_M,
    REAL_DRIVE_PROFILE,
    REPRODUCTION_TOLERANCE,
    RK4_TIMESTEP_S,
)
from agrosim.engines import get
from agrosim.engines.base import SimulationResult
from agrosim.model import ArmParameters
from agrosim.physics.two_inertia import TwoInertiaDrive
from agrosim.plan import build_plan
from agrosim.scenario import TABLE1_VARIANTS, variant
from agrosim.scenario.budget import available_cores
from agrosim.scenario.path import memoised_ik
from agrosim.studies import drives as real
from agrosim.studies.audit import audit_report
from agrosim.studies.beside import Beside
from agrosim.studies.claims import Claim, braking_ring, judge_claims
from agrosim.studies.factorial import (
    QUANTITIES,
    ChoiceEffect,
    ChoiceResult,
    choice_effects,
    choice_study,
    fit_drives,
    maxima_of,
)
from agrosim.studies.ringing import Ring, ring_summary
from agrosim.studies.robustness import Frontier, frontier, robustness
from agrosim.studies.shaping import ShapingStudy, shaping_study
from agrosim.studies.valley import PoseModes, Valley, fit_modes, fit_valley

STAGES = (
    "variants on MuJoCo and the analytic model",
    "Pinocchio audit",
    "factorial over the modelling choices",
    "fitting k and c to the published maxima",
    "checking the claims",
    "compensations: robustness and speed–accuracy frontier",
    "input shaping: theory, schedule, robustness, combination",
    "real drive: remedies, frontier and the paper's drive as its limit",
)
"""The study's stages, in order (the progress display names them)."""


@dataclass(frozen=True)
class Reproduction:
    """Everything the reproduction measured."""

    arm: ArmParameters
    """The model file's arm (its drive values are the paper's k and c)."""
    compensation: str
    """The drive command shaping of the Table 1 runs, compensation and shaper in one word
    (:func:`agrosim.choices.compensation_label`; the paper's setup is ``none``)."""
    runs_mujoco: dict[str, SimulationResult]
    runs_analytic: dict[str, SimulationResult]
    audit: dict[str, Any]
    choices: list[ChoiceResult]
    """The factorial, closest to the paper first."""
    fit: ChoiceResult
    valley: Valley
    """The fit's misfit over k and c/k: how tightly the published maxima pin each down."""
    modes_fit: tuple[PoseModes, PoseModes]
    """Linearised modes at the path's start and end with the fitted k and c."""
    modes_paper: tuple[PoseModes, PoseModes]
    """The same with the printed k and c."""
    claims: list[Claim]
    robustness: list[dict[str, Any]]
    frontier: Frontier
    frontier_model_error: Frontier
    ring: Ring
    """Variant III's ring after braking (MuJoCo run), fitted, beside the linearised modes."""
    shaping: ShapingStudy
    real_drive: RealDrive
    elapsed_s: float
    """The whole study's wall time [s]."""
    stage_s: dict[str, float]
    """Each stage's own time [s], measured in the process it ran in (:data:`STAGES`; the
    input-shaping and real-drive parts may run beside the rest, so these can add up to more
    than :attr:`elapsed_s`)."""

    @property
    def best(self) -> ChoiceResult:
        """The factorial's combination closest to the paper."""
        return self.choices[0]

    def headline(self) -> list[dict[str, Any]]:
        """Per variant: the paper's max Δp_z and both engines' max |Δp| per axis over the motion."""
        rows = []
        for v in TABLE1_VARIANTS:
            m = self.runs_mujoco[v].max_abs_error_m(self.runs_mujoco[v].duration_s)
            a = self.runs_analytic[v].max_abs_error_m(self.runs_analytic[v].duration_s)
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

    def summary(self) -> dict[str, Any]:
        """The numbers written to ``summary.json``."""
        best = self.best
        return {
            "headline": self.headline(),
            "best_choice": {**best.choice, "max_dz_m": best.max_dz_m, "rel_diff": best.rel_diff},
            "reproduction_tolerance": REPRODUCTION_TOLERANCE,
            "any_within_tolerance": any(c.reproduces for c in self.choices),
            "fit": {
                "choice": self.fit.choice,
                "max_dz_m": self.fit.max_dz_m,
                "rel_diff": self.fit.rel_diff,
            },
            "claims": [
                {"claim": c.claim, "verdict": c.verdict, "holds": c.holds, "evidence": c.evidence}
                for c in self.claims
            ],
            "compensation": self.compensation,
            "robustness": self.robustness,
            "frontier_mps": _limits(self.frontier),
            "frontier_with_model_error_mps": _limits(self.frontier_model_error),
            "joint_speed_limit_vmax_mps": self.frontier.joint_speed_limit_mps,
            "frontier_reasons": _reasons(self.frontier),
            "real_drive": self.real_drive.summary(),
            **self.identifiability_summary(),
            **self.ringing(),
            "shaping": self.shaping.summary(),
            "elapsed_s": self.elapsed_s,
            "stage_s": self.stage_s,
        }

    @property
    def effects(self) -> list[ChoiceEffect]:
        """Each open choice's effect on the maxima, from the factorial."""
        return choice_effects(self.choices)

    def identifiability_summary(self) -> dict[str, Any]:
        """What the factorial, the fit and the joint-speed check do and do not pin down."""
        speed = self.frontier.joint_speed
        by_key = {tuple(sorted(c.choice.items())): c for c in self.choices}
        effects = []
        for e in self.effects:
            default = {c.name: c.default for c in MODELLING_CHOICES}
            switched = by_key[tuple(sorted({**default, e.choice: e.value}.items()))]
            base = by_key[tuple(sorted(default.items()))]
            effects.append(
                {
                    "choice": e.choice,
                    "value": e.value,
                    "default": default[e.choice],
                    "maxima_m": _per_variant(maxima_of(switched)),
                    "default_maxima_m": _per_variant(maxima_of(base)),
                    "change_m": _per_variant(e.change_m),
                    "largest_m": e.largest_m,
                    "largest_at": list(e.largest_at),
                    "largest_any_m": e.largest_any_m,
                    "worst_rel": switched.worst_rel,
                    "default_worst_rel": base.worst_rel,
                }
            )
        damper = self.choices[0].choice["damper"]
        leading = next(
            (i for i, c in enumerate(self.choices) if c.choice["damper"] != damper),
            len(self.choices),
        )
        three_way = self.audit["three_way"]
        return {
            "factorial": {
                "combinations": len(self.choices),
                "leading_with_best_damper": leading,
                "best_worst_rel": self.best.worst_rel,
            },
            "choice_effects": effects,
            "paper_drives": {
                "stiffness_nm_per_rad": float(self.arm.stiffness_nm_per_rad[0]),
                "damping_nms_per_rad": float(self.arm.damping_nms_per_rad[0]),
            },
            "fit_valley": self.valley.summary(),
            "fit_modes": [m.summary() for m in self.modes_fit],
            "paper_modes": [m.summary() for m in self.modes_paper],
            "joint_speed_threshold": None
            if speed is None
            else {
                "below_mps": speed.below_mps,
                "above_mps": speed.above_mps,
                "joint": speed.excess.joint,
                "time_s": speed.excess.time_s,
                "speed_rad_s": speed.excess.speed_rad_s,
            },
            "audit": {
                "three_way_samples": three_way["samples"],
                "three_way_max_rel": max(
                    p["max_rel"] for n, p in three_way["pairs"].items() if "_vs_pinocchio_" in n
                ),
                "consequence": self.audit["consequence"],
            },
        }

    def ringing(self) -> dict[str, Any]:
        """Variant III's ring after braking: the dominant and second fitted modes, and all."""
        main, second = self.ring.by_amplitude[:2]
        return {
            "ringing_hz": main.frequency_hz,
            "ringing_damping_ratio": main.zeta,
            "ringing_second_hz": second.frequency_hz,
            "ringing_second_damping_ratio": second.zeta,
            "ringing_modes": ring_summary(self.ring.fit),
            "ringing_linear_modes": [
                {"f_n_hz": m.f_n_hz, "f_d_hz": m.f_d_hz, "zeta": m.zeta} for m in self.ring.linear
            ],
        }


def _per_variant(rows: Any) -> dict[str, dict[str, float]]:
    """{variant: {x, y, z, norm: value}} from rows per variant of the four maxima."""
    return {
        v: {q: float(x) for q, x in zip(QUANTITIES, row, strict=True)}
        for v, row in zip(TABLE1_VARIANTS, rows, strict=True)
    }


def _limits(f: Frontier) -> dict[str, float | None]:
    return {f"{c}@{1e3 * tol:g}mm": v for (c, tol), v in f.limit_mps.items()}


def _reasons(f: Frontier) -> dict[str, str]:
    return {f"{c}@{1e3 * tol:g}mm": v for (c, tol), v in f.reason.items()}


@dataclass(frozen=True)
class RealDrive:
    """The remedies and the frontier answered again for a two-inertia drive."""

    drive: TwoInertiaDrive
    """The drive (the preset unless ``reproduce --drive FILE``)."""
    profile: str
    """The speed profile of its studies (the feedforward needs a continuous jerk)."""
    report: list[dict[str, Any]]
    """The drive report on Table 1's variants, trapezoid, no compensation."""
    robustness: list[dict[str, Any]]
    """Max ‖Δp‖ per compensation × perturbation × variant, with the drive report."""
    paper_robustness: list[dict[str, Any]]
    """The paper's drive on the same profile with the ``relative`` damper reading (the preset
    reads the paper's c as its transmission damping), nominal model only."""
    frontier: Frontier
    """The frontier with the torque limit in force and the speed limit checked."""
    limit: list[dict[str, Any]]
    """The gap to the paper's drive along the limit schedule."""
    feedforward: list[dict[str, Any]]
    """The nominal feedforward with the drive's limit and a clipping one."""
    numerics: dict[str, dict[str, float]]
    """The batched engine's error on each remedies table, by step halving."""
    elapsed_s: float
    """What this part of the study cost [s]."""

    def summary(self) -> dict[str, Any]:
        """The numbers written to ``summary.json`` under ``real_drive``."""
        return {
            "drive": self.drive.to_dict(),
            "profile": self.profile,
            "report": self.report,
            "robustness": self.robustness,
            "paper_robustness": self.paper_robustness,
            "frontier_mps": _limits(self.frontier),
            "frontier_reasons": _reasons(self.frontier),
            "limit": self.limit,
            "feedforward": self.feedforward,
            "numerics": self.numerics,
            "elapsed_s": self.elapsed_s,
        }


def real_drive_study(
    drive: TwoInertiaDrive,
    model: str | Path | None,
    paper_robust: list[dict[str, Any]] | None = None,
) -> RealDrive:
    """The real-drive part of the study, on the batched engine throughout.

    ``paper_robust`` is the paper drive's robustness table of the same run (``None``: computed
    here, the same table), whose numerics this checks too (:func:`paper_drive_numerics`).
    """
    part = _real_drive_part(drive, model)
    t0 = time.perf_counter()
    if paper_robust is None:
        paper_robust = robustness(model=model)
    paper = paper_drive_numerics(model, paper_robust)
    return with_paper_numerics(part, paper, time.perf_counter() - t0)


def _real_drive_part(drive: TwoInertiaDrive, model: str | Path | None) -> RealDrive:
    """:func:`real_drive_study` without the paper drive's numerics (only the real drive's)."""
    t0 = time.perf_counter()
    profile = REAL_DRIVE_PROFILE
    robust = robustness(model=model, drive=drive, profile=profile)
    halved = robustness(model=model, drive=drive, profile=profile, timestep_s=RK4_TIMESTEP_S / 2)
    paper_same = robustness("relative", model=model, profile=profile, perturbations=("nominal",))
    return RealDrive(
        drive,
        profile,
        real.drive_report(drive, model=model),
        robust,
        paper_same,
        frontier(
            choices.REAL_FRONTIER_GRID,
            7,
            model=model,
            drive=drive,
            profile=profile,
            search_mps=choices.REAL_FRONTIER_SEARCH_VMAX_MPS,
        ),
        real.limit_study(model=model, base=drive),
        real.feedforward_under_saturation(drive, model=model),
        {"real_drive": real.numerics(robust, halved)},
        time.perf_counter() - t0,
    )


def paper_drive_numerics(
    model: str | Path | None, paper_robust: list[dict[str, Any]]
) -> dict[str, float]:
    """The batched engine's error on the paper drive's remedies table, by halving its step."""
    return real.numerics(paper_robust, robustness(model=model, timestep_s=RK4_TIMESTEP_S / 2))


def with_paper_numerics(part: RealDrive, paper: dict[str, float], took_s: float) -> RealDrive:
    """``part`` with the paper drive's numerics added and ``took_s`` [s], their time, to its."""
    numerics = {**part.numerics, "paper_drive": paper}
    return replace(part, numerics=numerics, elapsed_s=part.elapsed_s + took_s)


def beside_parts(
    model: str | Path | None, drive: TwoInertiaDrive | None
) -> tuple[ShapingStudy, float, RealDrive]:
    """The parts that need nothing from the rest: input shaping (and its time [s]), real drive.

    ``drive``: the study's (``None``: the paper's, whose real-drive part uses the preset). The
    real drive's part comes without the paper drive's numerics, which need the robustness
    table the rest computes (:func:`with_paper_numerics` adds them).
    """
    with memoised_ik():  # its stages share the references' IK, as the rest's do
        t0 = time.perf_counter()
        shaping = shaping_study(model)
        shaping_s = time.perf_counter() - t0
        return shaping, shaping_s, _real_drive_part(drive or real.preset(), model)


def run_reproduction(
    model: str | Path | None = None,
    compensation: str = DEFAULT_COMPENSATION,
    stage: Callable[[str], None] | None = None,
    drive: TwoInertiaDrive | None = None,
    processes: int = choices.REPRODUCTION_PROCESSES,
    beside: Beside | None = None,
) -> Reproduction:
    """Run the whole study on the arm of ``model``; ``stage(name)`` is told as each stage starts.

    ``compensation`` (a compensation, or its shorthand ``shaped[:KIND]``,
    :func:`agrosim.choices.split_compensation`) shapes the drive command of the three Table 1
    runs and ``drive`` (``None``: the paper's) drives them; the factorial always uses the
    paper's setup. The real-drive part uses ``drive``, or the shipped preset when it is the
    paper's.

    With ``processes`` = 2 (and two cores to run on) the input-shaping and real-drive parts run
    in a second process beside the rest (:mod:`agrosim.studies.beside`); 1 runs every stage
    here, one after another. The results are the same. ``beside``: that process, already
    started by the caller (:func:`agrosim.studies.beside.reproduction_parts` with the same
    ``model`` and ``drive``; the caller ends it).
    """
    t_start = time.perf_counter()
    tell = stage or (lambda _name: None)
    real_drive = drive or real.preset()
    parts: dict[str, float] = {}
    with contextlib.ExitStack() as stack:
        stack.enter_context(memoised_ik())  # its stages share the references' IK
        other = beside
        if other is None and processes > 1 and available_cores() > 1:
            other = stack.enter_context(Beside(beside_parts, model, drive))

        def timed(name: str) -> None:
            tell(name)
            parts[name] = time.perf_counter()

        timed(STAGES[0])
        mj, an = get("mujoco"), get("analytic")
        runs_mj: dict[str, SimulationResult] = {}
        runs_an: dict[str, SimulationResult] = {}
        for v in TABLE1_VARIANTS:
            plan = build_plan(variant(v, compensation=compensation, drive=drive), model)
            runs_mj[v] = mj.simulate(plan)
            runs_an[v] = an.simulate(plan)
        timed(STAGES[1])
        audit = audit_report(model)
        timed(STAGES[2])
        factorial = choice_study(model)
        timed(STAGES[3])
        fit = fit_drives(model, {**factorial[0].choice, "equations": "derived"})
        valley = fit_valley(model, fit)
        timed(STAGES[4])
        plan_i = build_plan(variant("I"), model)
        arm = plan_i.nominal
        k_fit, c_fit = (
            float(fit.choice[n]) for n in ("stiffness_nm_per_rad", "damping_nms_per_rad")
        )
        modes_fit = fit_modes(arm, plan_i.scenario, k_fit, c_fit)
        k0, c0 = float(arm.stiffness_nm_per_rad[0]), float(arm.damping_nms_per_rad[0])
        modes_paper = fit_modes(arm, plan_i.scenario, k0, c0)
        ring = braking_ring(arm, runs_mj["III"])
        claims = judge_claims(arm, runs_mj, ring)
        timed(STAGES[5])
        robust = robustness(model=model)
        front = frontier(model=model)
        front_err = frontier(
            compensations=("feedforward", "feedback"),
            perturbation=FRONTIER_MODEL_ERROR,
            model=model,
        )
        timed(STAGES[6])
        if other is not None:
            t_paper = time.perf_counter()
            paper = paper_drive_numerics(model, robust)  # while the second process works
            paper_s = time.perf_counter() - t_paper
            shaping, shaping_s, part = other.result()
            tell(STAGES[7])
            real_part = with_paper_numerics(part, paper, paper_s)
        else:
            shaping = shaping_study(model)
            shaping_s = time.perf_counter() - parts[STAGES[6]]
            tell(STAGES[7])
            real_part = real_drive_study(real_drive, model, robust)
    marks = [*(parts[n] for n in STAGES[:6]), parts[STAGES[6]]]
    own = {n: b - a for n, a, b in zip(STAGES[:6], marks[:-1], marks[1:], strict=True)}
    own |= {STAGES[6]: shaping_s, STAGES[7]: real_part.elapsed_s}
    return Reproduction(
        arm,
        runs_mj["I"].scenario.compensation_label,
        runs_mj,
        runs_an,
        audit,
        factorial,
        fit,
        valley,
        modes_fit,
        modes_paper,
        claims,
        robust,
        front,
        front_err,
        ring,
        shaping,
        real_part,
        time.perf_counter() - t_start,
        own,
    )

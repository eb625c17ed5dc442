"""``agrosim reproduce``: the paper's study end to end, as numbers a report can be written from.

Runs the three Table 1 variants on MuJoCo and the analytic model, the Pinocchio audit, the
factorial over the open modelling choices and a fit of the drives, judges each of the paper's
claims, measures the compensations beyond the paper (robustness and the speed–accuracy
frontier), and answers them again for a real drive — a two-inertia drive with its torque and
speed limits — beside the paper's ideal one, with the paper's drive shown as its limit.
:mod:`agrosim.outputs.reproduction_report` writes the report from the result.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agrosim import choices
from agrosim.choices import (
    DEFAULT_COMPENSATION,
    FRONTIER_MODEL_ERROR,
    PAPER_MAX_DZ_M,
    REAL_DRIVE_PROFILE,
    REPRODUCTION_TOLERANCE,
    RK4_TIMESTEP_S,
    CompensationName,
)
from agrosim.engines import get
from agrosim.engines.base import SimulationResult
from agrosim.model import ArmParameters
from agrosim.physics.two_inertia import TwoInertiaDrive
from agrosim.plan import build_plan
from agrosim.scenario import TABLE1_VARIANTS, variant
from agrosim.studies import drives as real
from agrosim.studies.audit import audit_report
from agrosim.studies.claims import Claim, judge_claims
from agrosim.studies.factorial import ChoiceResult, choice_study, fit_drives
from agrosim.studies.robustness import Frontier, frontier, robustness

STAGES = (
    "variants on MuJoCo and the analytic model",
    "Pinocchio audit",
    "factorial over the modelling choices",
    "fitting k and c to the published maxima",
    "checking the claims",
    "compensations: robustness and speed–accuracy frontier",
    "real drive: remedies, frontier and the paper's drive as its limit",
)
"""The study's stages, in order (the progress display names them)."""


@dataclass(frozen=True)
class Reproduction:
    """Everything the reproduction measured."""

    arm: ArmParameters
    """The model file's arm (its drive values are the paper's k and c)."""
    compensation: CompensationName
    """The drive command shaping of the Table 1 runs (the paper's setup is ``none``)."""
    runs_mujoco: dict[str, SimulationResult]
    runs_analytic: dict[str, SimulationResult]
    audit: dict[str, Any]
    choices: list[ChoiceResult]
    """The factorial, closest to the paper first."""
    fit: ChoiceResult
    claims: list[Claim]
    robustness: list[dict[str, Any]]
    frontier: Frontier
    frontier_model_error: Frontier
    real_drive: RealDrive
    elapsed_s: float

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
            "elapsed_s": self.elapsed_s,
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
    """The batched engine's error on each remedies table, by step doubling."""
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
    drive: TwoInertiaDrive, model: str | Path | None, paper_robust: list[dict[str, Any]]
) -> RealDrive:
    """The real-drive part of the study, on the batched engine throughout.

    ``paper_robust`` is the paper drive's robustness table of the same run, whose numerics this
    checks too.
    """
    t0 = time.perf_counter()
    profile = REAL_DRIVE_PROFILE
    robust = robustness(model=model, drive=drive, profile=profile)
    doubled = robustness(model=model, drive=drive, profile=profile, timestep_s=2 * RK4_TIMESTEP_S)
    paper_doubled = robustness(model=model, timestep_s=2 * RK4_TIMESTEP_S)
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
        {
            "real_drive": real.numerics(robust, doubled),
            "paper_drive": real.numerics(paper_robust, paper_doubled),
        },
        time.perf_counter() - t0,
    )


def run_reproduction(
    model: str | Path | None = None,
    compensation: CompensationName = DEFAULT_COMPENSATION,
    stage: Callable[[str], None] | None = None,
    drive: TwoInertiaDrive | None = None,
) -> Reproduction:
    """Run the whole study on the arm of ``model``; ``stage(name)`` is told as each stage starts.

    ``compensation`` shapes the drive command of the three Table 1 runs and ``drive`` (``None``:
    the paper's) drives them; the factorial always uses the paper's setup. The real-drive part
    uses ``drive``, or the shipped preset when it is the paper's.
    """
    t_start = time.perf_counter()
    tell = stage or (lambda _name: None)
    tell(STAGES[0])
    mj, an = get("mujoco"), get("analytic")
    runs_mj: dict[str, SimulationResult] = {}
    runs_an: dict[str, SimulationResult] = {}
    for v in TABLE1_VARIANTS:
        plan = build_plan(variant(v, compensation=compensation, drive=drive), model)
        runs_mj[v] = mj.simulate(plan)
        runs_an[v] = an.simulate(plan)
    tell(STAGES[1])
    audit = audit_report(model)
    tell(STAGES[2])
    factorial = choice_study(model)
    tell(STAGES[3])
    fit = fit_drives(model, {**factorial[0].choice, "equations": "derived"})
    tell(STAGES[4])
    arm = build_plan(variant("I"), model).nominal
    claims = judge_claims(arm, runs_mj)
    tell(STAGES[5])
    robust = robustness(model=model)
    front = frontier(model=model)
    front_err = frontier(
        compensations=("feedforward", "feedback"), perturbation=FRONTIER_MODEL_ERROR, model=model
    )
    tell(STAGES[6])
    real_part = real_drive_study(drive or real.preset(), model, robust)
    return Reproduction(
        arm,
        compensation,
        runs_mj,
        runs_an,
        audit,
        factorial,
        fit,
        claims,
        robust,
        front,
        front_err,
        real_part,
        time.perf_counter() - t_start,
    )

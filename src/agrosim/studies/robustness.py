"""Beyond the paper: how far each compensation lets the arm go, and how robustly.

Two studies on the batched analytic engine (the sweep path):

* :func:`robustness` — every compensation on the three Table 1 variants, with the controller's
  model right, wrong by ±10 % in link mass or in drive stiffness, or ignorant of a 1 kg payload;
* :func:`frontier` — for the tolerances :data:`agrosim.choices.TOLERANCES_M` on the distance
  ‖Δp‖, the largest v_max (a_max = 5 s⁻¹ · v_max, the paper's ratio) whose error stays within
  tolerance, per compensation.

Both take a ``drive``: ``None`` for the paper's ideal drive, or a two-inertia drive, whose torque
limit is in force (simulated) and whose motor speed limit is checked: with it a speed counts as
within the frontier only if no motor exceeds its speed limit, and each frontier says why it stops
— ``error`` (the tolerance is exceeded with the motors within their limits), ``torque`` (it is
exceeded while a motor's torque clips), ``speed`` (a motor exceeds its speed limit first) — or
that it does not stop in the searched range (``search range``; the paper's drive has no limits).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agrosim import choices
from agrosim.choices import AMAX_PER_VMAX_PER_S, COMPENSATION, TOLERANCES_M
from agrosim.physics.two_inertia import TwoInertiaDrive
from agrosim.scenario.checks import SpeedThreshold
from agrosim.studies.sweep import SweepGrid, run_sweep

ENGINE = "analytic-rk4"
"""The engine of both studies: the batched one, verified against MuJoCo and the adaptive one."""
FRONTIER_TAIL_S = 0.1
"""Tail of the frontier's runs [s]: only the motion's error counts, so a short tail suffices."""
PERTURBATIONS: dict[str, tuple[dict[str, Any], float]] = {
    "nominal": ({}, 0.0),
    "mass +10 %": ({"controller_mass_scale": 1.1}, 0.0),
    "mass −10 %": ({"controller_mass_scale": 0.9}, 0.0),
    "stiffness +10 %": ({"controller_stiffness_scale": 1.1}, 0.0),
    "stiffness −10 %": ({"controller_stiffness_scale": 0.9}, 0.0),
    "1 kg payload": ({}, 1.0),
}
"""Controller-model errors (the plant keeps its true values) and an unknown payload [kg]."""


def robustness(
    damper: str | None = None,
    model: str | Path | None = None,
    drive: TwoInertiaDrive | None = None,
    profile: str | None = None,
    timestep_s: float | None = None,
    perturbations: tuple[str, ...] = tuple(PERTURBATIONS),
) -> list[dict[str, Any]]:
    """Max ‖Δp‖ over the motion for every compensation × perturbation × Table 1 variant.

    ``timestep_s`` overrides the batched engine's step (the numerics check halves it). With a
    two-inertia drive each row also carries the drive report's peak torque, clipped fraction
    and peak motor speed per joint.
    """
    from agrosim.scenario import TABLE1_VARIANTS

    rows = []
    for label in perturbations:
        errors, payload = PERTURBATIONS[label]
        grid = SweepGrid(
            vmax_mps=tuple(v for v, _ in TABLE1_VARIANTS.values()),
            amax_ratio=AMAX_PER_VMAX_PER_S,
            compensation=COMPENSATION.values,
            payload_kg=(payload,),
            engine=ENGINE,
            **errors,
            **_options(damper, drive, profile),
        )
        for r in run_sweep(grid, model=model, timestep_s=timestep_s):
            variant = next(n for n, (v, _) in TABLE1_VARIANTS.items() if v == r["vmax_mps"])
            row = {
                "perturbation": label,
                "compensation": r["compensation"],
                "variant": variant,
                "max_norm_error_m": r["max_norm_error_m"],
            }
            rows.append(row | _drive_row(r))
    return rows


def _options(
    damper: str | None, drive: TwoInertiaDrive | None, profile: str | None
) -> dict[str, Any]:
    out: dict[str, Any] = {} if damper is None else {"damper": (damper,)}
    if drive is not None:
        out["drive"] = drive
    if profile is not None:
        out["profile"] = profile
    return out


def _drive_row(r: dict[str, Any]) -> dict[str, Any]:
    """A sweep row's drive report (lists per joint), or nothing for the paper's drive."""
    from agrosim.engines.base import REPORT_KEYS

    if f"{REPORT_KEYS[0]}_1" not in r:
        return {}
    return {key: [r[f"{key}_{j}"] for j in (1, 2, 3)] for key in REPORT_KEYS}


REASONS = ("error", "torque", "speed", "search range")
"""Why a frontier stops (module doc); ``search range``: it does not, up to the searched top."""


@dataclass(frozen=True)
class Frontier:
    """The speed–accuracy frontier of each compensation."""

    vmax_mps: np.ndarray
    """The coarse search grid [m/s]."""
    error_m: dict[str, np.ndarray]
    """max ‖Δp‖ over the motion per compensation on the grid [m]."""
    limit_mps: dict[tuple[str, float], float | None]
    """(compensation, tolerance [m]) → largest v_max within tolerance [m/s]; ``None``: not even
    the slowest searched speed; ``inf``: the fastest searched speed still is."""
    joint_speed: SpeedThreshold | None
    """Where along v_max a joint starts to exceed 2π rad/s (``agrosim simulate --strict``'s check),
    bisected to :data:`agrosim.choices.JOINT_SPEED_THRESHOLD_TOL_MPS`; ``None``: not within the
    search range."""
    reason: dict[tuple[str, float], str] = field(default_factory=dict)
    """(compensation, tolerance [m]) → why the frontier stops there (:data:`REASONS`)."""
    drive: bool = False
    """Whether a two-inertia drive's limits were in force."""

    @property
    def joint_speed_limit_mps(self) -> float | None:
        """Smallest v_max found at which a joint exceeds 2π rad/s [m/s] (``None``: none)."""
        return None if self.joint_speed is None else self.joint_speed.above_mps


@dataclass(frozen=True)
class _Point:
    error_m: float
    clipped: bool
    too_fast: bool

    def within(self, tol: float) -> bool:
        return self.error_m <= tol and not self.too_fast

    def why(self) -> str:
        return "speed" if self.too_fast else "torque" if self.clipped else "error"


def _points(
    vmax: list[float],
    compensations: list[str],
    options: dict[str, Any],
    errors: dict[str, Any],
    model: str | Path | None,
) -> list[_Point]:
    """Max ‖Δp‖ and the drive's limits for paired (v_max, compensation) cases, in order.

    One batch for all of them (the frontier's rounds are a few cases per compensation).
    """
    from agrosim.engines import get
    from agrosim.scenario import Scenario
    from agrosim.studies.sweep import run_chunk

    drive = options.get("drive")
    base = {k: (v[0] if k == "damper" else v) for k, v in options.items()}
    cases = [
        Scenario(
            vmax_mps=v,
            amax_mps2=AMAX_PER_VMAX_PER_S * v,
            compensation=comp,  # type: ignore[arg-type]
            tail_s=FRONTIER_TAIL_S,
            name=f"frontier {comp} {v:.6g}",
            **base,
            **errors,
        )
        for v, comp in zip(vmax, compensations, strict=True)
    ]
    rows = run_chunk(ENGINE, list(enumerate(cases)), model, runner=get(ENGINE))
    out = []
    for row in rows:
        rep = _drive_row(row)
        clipped = bool(rep) and max(rep["saturated_fraction"]) > 0
        too_fast = bool(rep) and any(
            s > lim
            for s, lim in zip(rep["peak_motor_speed_radps"], drive.speed_max, strict=True)  # type: ignore[union-attr]
        )
        out.append(_Point(row["max_norm_error_m"], clipped, too_fast))
    return out


def frontier(
    n_grid: int = 25,
    bisections: int = 6,
    damper: str | None = None,
    compensations: tuple[str, ...] = COMPENSATION.values,
    perturbation: str = "nominal",
    model: str | Path | None = None,
    drive: TwoInertiaDrive | None = None,
    profile: str | None = None,
    search_mps: tuple[float, float] = choices.FRONTIER_SEARCH_VMAX_MPS,
) -> Frontier:
    """Search, per compensation and tolerance, the largest v_max whose max ‖Δp‖ stays within it.

    ``perturbation`` (a key of :data:`PERTURBATIONS` without payload) sets the controller's
    model error; ``drive`` a two-inertia drive (its motor speed limit then bounds the frontier
    too, module doc), ``profile`` the speed profile.

    A geometric grid over ``search_mps`` brackets the first crossing; bisection on v_max, all
    brackets in one batch per round, narrows it to
    (grid ratio)^(1/2^bisections). The reason is read at the bracket's failing end.
    """
    from agrosim.model import load_parameters
    from agrosim.scenario import Scenario
    from agrosim.scenario.checks import joint_speed_threshold

    errors, payload = PERTURBATIONS[perturbation]
    if payload:
        raise ValueError("the frontier takes controller-model errors, not a payload")
    options = _options(damper, drive, profile)
    v = np.geomspace(*search_mps, n_grid)
    comps = list(compensations)
    flat = _points([float(x) for x in v for _ in comps], comps * n_grid, options, errors, model)
    pts = {r: flat[i :: len(comps)] for i, r in enumerate(comps)}
    err = {r: np.array([p.error_m for p in pts[r]]) for r in comps}
    brackets: dict[tuple[str, float], tuple[float, float, _Point]] = {}
    limit: dict[tuple[str, float], float | None] = {}
    reason: dict[tuple[str, float], str] = {}
    for r in comps:
        for tol in TOLERANCES_M:
            bad = [i for i, p in enumerate(pts[r]) if not p.within(tol)]
            if not bad:
                limit[(r, tol)], reason[(r, tol)] = float("inf"), "search range"
            elif bad[0] == 0:
                limit[(r, tol)], reason[(r, tol)] = None, pts[r][0].why()
            else:
                brackets[(r, tol)] = (float(v[bad[0] - 1]), float(v[bad[0]]), pts[r][bad[0]])
    for _ in range(bisections):
        if not brackets:
            break
        keys = list(brackets)
        mids = [float(np.sqrt(brackets[k][0] * brackets[k][1])) for k in keys]
        found = _points(mids, [k[0] for k in keys], options, errors, model)
        for k, mid, p in zip(keys, mids, found, strict=True):
            lo, hi, at_hi = brackets[k]
            brackets[k] = (mid, hi, at_hi) if p.within(k[1]) else (lo, mid, p)
    for k, (lo, _, at_hi) in brackets.items():
        limit[k], reason[k] = lo, at_hi.why()
    base = Scenario(profile=profile) if profile is not None else Scenario()  # type: ignore[arg-type]
    speed = joint_speed_threshold(load_parameters(model), base)
    return Frontier(v, err, limit, speed, reason, drive is not None)

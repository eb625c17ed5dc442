"""Beyond the paper: how far each compensation lets the arm go, and how robustly.

Two studies on the batched analytic engine (the sweep path):

* :func:`robustness` — every compensation on the three Table 1 variants, with the controller's
  model right, wrong by ±10 % in link mass or in drive stiffness, or ignorant of a 1 kg payload;
* :func:`frontier` — for the tolerances :data:`agrosim.choices.TOLERANCES_M` on the distance
  ‖Δp‖, the largest v_max (a_max = 5 s⁻¹ · v_max, the paper's ratio) whose error stays within
  tolerance, per compensation.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agrosim import choices
from agrosim.choices import AMAX_PER_VMAX_PER_S, COMPENSATION, TOLERANCES_M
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


def robustness(damper: str | None = None, model: str | Path | None = None) -> list[dict[str, Any]]:
    """Max ‖Δp‖ over the motion for every compensation × perturbation × Table 1 variant."""
    from agrosim.scenario import TABLE1_VARIANTS

    rows = []
    for label, (errors, payload) in PERTURBATIONS.items():
        grid = SweepGrid(
            vmax_mps=tuple(v for v, _ in TABLE1_VARIANTS.values()),
            amax_ratio=AMAX_PER_VMAX_PER_S,
            compensation=COMPENSATION.values,
            payload_kg=(payload,),
            engine=ENGINE,
            **errors,
            **_damper(damper),
        )
        for r in run_sweep(grid, model=model):
            variant = next(n for n, (v, _) in TABLE1_VARIANTS.items() if v == r["vmax_mps"])
            rows.append(
                {
                    "perturbation": label,
                    "compensation": r["compensation"],
                    "variant": variant,
                    "max_norm_error_m": r["max_norm_error_m"],
                }
            )
    return rows


def _damper(damper: str | None) -> dict[str, Any]:
    return {} if damper is None else {"damper": (damper,)}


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

    @property
    def joint_speed_limit_mps(self) -> float | None:
        """Smallest v_max found at which a joint exceeds 2π rad/s [m/s] (``None``: none)."""
        return None if self.joint_speed is None else self.joint_speed.above_mps


def _errors(
    vmax: list[float],
    compensations: list[str],
    damper: str | None,
    errors: dict[str, Any],
    model: str | Path | None,
) -> list[float]:
    """Max ‖Δp‖ for paired (v_max, compensation) cases, in order."""
    cases = list(zip(vmax, compensations, strict=True))
    out = [0.0] * len(cases)
    for comp in sorted(set(compensations)):
        idx = [i for i, (_, r) in enumerate(cases) if r == comp]
        grid = SweepGrid(
            vmax_mps=tuple(vmax[i] for i in idx),
            amax_ratio=AMAX_PER_VMAX_PER_S,
            compensation=(comp,),
            engine=ENGINE,
            tail_s=FRONTIER_TAIL_S,
            **_damper(damper),
            **errors,
        )
        for i, row in zip(idx, run_sweep(grid, model=model), strict=True):
            out[i] = row["max_norm_error_m"]
    return out


def frontier(
    n_grid: int = 25,
    bisections: int = 6,
    damper: str | None = None,
    compensations: tuple[str, ...] = COMPENSATION.values,
    perturbation: str = "nominal",
    model: str | Path | None = None,
) -> Frontier:
    """Search, per compensation and tolerance, the largest v_max whose max ‖Δp‖ stays within it.

    ``perturbation`` (a key of :data:`PERTURBATIONS` without payload) sets the controller's
    model error.

    A geometric grid over :data:`agrosim.choices.FRONTIER_SEARCH_VMAX_MPS` brackets the first
    crossing; bisection on v_max, all brackets in one batch per round, narrows it to
    (grid ratio)^(1/2^bisections).
    """
    from agrosim.model import load_parameters
    from agrosim.scenario import Scenario
    from agrosim.scenario.checks import joint_speed_threshold

    errors, payload = PERTURBATIONS[perturbation]
    if payload:
        raise ValueError("the frontier takes controller-model errors, not a payload")
    v = np.geomspace(*choices.FRONTIER_SEARCH_VMAX_MPS, n_grid)
    comps = list(compensations)
    flat = _errors([float(x) for x in v for _ in comps], comps * n_grid, damper, errors, model)
    err = {r: np.array(flat[i :: len(comps)]) for i, r in enumerate(comps)}
    brackets: dict[tuple[str, float], tuple[float, float]] = {}
    limit: dict[tuple[str, float], float | None] = {}
    for r in comps:
        for tol in TOLERANCES_M:
            bad = np.flatnonzero(err[r] > tol)
            if bad.size == 0:
                limit[(r, tol)] = float("inf")
            elif bad[0] == 0:
                limit[(r, tol)] = None
            else:
                brackets[(r, tol)] = (float(v[bad[0] - 1]), float(v[bad[0]]))
    for _ in range(bisections):
        if not brackets:
            break
        keys = list(brackets)
        mids = [float(np.sqrt(brackets[k][0] * brackets[k][1])) for k in keys]
        errs = _errors(mids, [k[0] for k in keys], damper, errors, model)
        for k, mid, e in zip(keys, mids, errs, strict=True):
            lo, hi = brackets[k]
            brackets[k] = (mid, hi) if e <= k[1] else (lo, mid)
    for k, (lo, _) in brackets.items():
        limit[k] = lo
    speed = joint_speed_threshold(load_parameters(model), Scenario())
    return Frontier(v, err, limit, speed)

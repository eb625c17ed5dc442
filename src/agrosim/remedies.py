"""Beyond the paper: how far each command-shaping remedy lets the arm go, and how robustly.

Two studies on the batched analytic engine (the sweep path):

* :func:`robustness` — every remedy on the three Table 1 variants, with the controller's model
  right, wrong by ±10 % in link mass or in drive stiffness, or ignorant of a 1 kg payload at P;
* :func:`frontier` — for tolerances of 1, 2 and 5 mm on the distance ‖Δp‖, the largest v_max
  (a_max = 5 s⁻¹ · v_max, the paper's ratio) whose error stays within tolerance, per remedy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from agrosim.compensation import COMPENSATIONS
from agrosim.sweep import SweepGrid, run_sweep

REMEDIES = COMPENSATIONS
PERTURBATIONS: dict[str, tuple[dict[str, Any], float]] = {
    "nominal": ({}, 0.0),
    "mass +10 %": ({"controller_mass_scale": 1.1}, 0.0),
    "mass −10 %": ({"controller_mass_scale": 0.9}, 0.0),
    "stiffness +10 %": ({"controller_stiffness_scale": 1.1}, 0.0),
    "stiffness −10 %": ({"controller_stiffness_scale": 0.9}, 0.0),
    "1 kg payload": ({}, 1.0),
}
"""Controller-model errors (the plant keeps its true values) and an unknown payload [kg]."""
TOLERANCES_M = (1e-3, 2e-3, 5e-3)
AMAX_RATIO = 5.0
"""a_max / v_max of the paper's three variants [1/s]."""
SEARCH_VMAX = (0.05, 12.0)
"""Range of the frontier search [m/s]."""


def robustness(damping: str | None = None) -> list[dict[str, Any]]:
    """Max ‖Δp‖ over the motion for every remedy × perturbation × Table 1 variant."""
    from agrosim.scenario import TABLE1_VARIANTS

    rows = []
    for label, (errors, payload) in PERTURBATIONS.items():
        grid = SweepGrid(
            vmax_mps=tuple(v for v, _ in TABLE1_VARIANTS.values()),
            amax_ratio=AMAX_RATIO,
            compensation=REMEDIES,
            payload_kg=(payload,),
            engine="analytic",
            **errors,
            **_damping(damping),
        )
        for r in run_sweep(grid):
            variant = next(n for n, (v, _) in TABLE1_VARIANTS.items() if v == r["vmax_mps"])
            rows.append(
                {
                    "perturbation": label,
                    "remedy": r["compensation"],
                    "variant": variant,
                    "max_norm_error_m": r["max_norm_error_m"],
                }
            )
    return rows


def _damping(damping: str | None) -> dict[str, Any]:
    return {} if damping is None else {"damping": (damping,)}


@dataclass(frozen=True)
class Frontier:
    """The speed–accuracy frontier of each remedy."""

    vmax_mps: np.ndarray
    """The coarse search grid [m/s]."""
    error_m: dict[str, np.ndarray]
    """max ‖Δp‖ over the motion per remedy on the grid [m]."""
    limit_mps: dict[tuple[str, float], float | None]
    """(remedy, tolerance [m]) → largest v_max within tolerance [m/s]; ``None``: not even the
    slowest searched speed; ``inf``: the fastest searched speed still is."""
    joint_speed_limit_mps: float | None
    """Smallest searched v_max at which a joint exceeds 2π rad/s [m/s]."""


def _errors(
    vmax: list[float], remedies: list[str], damping: str | None, errors: dict[str, Any]
) -> list[float]:
    """Max ‖Δp‖ for paired (v_max, remedy) cases, in order."""
    cases = list(zip(vmax, remedies, strict=True))
    out = [0.0] * len(cases)
    for remedy in sorted(set(remedies)):
        idx = [i for i, (_, r) in enumerate(cases) if r == remedy]
        grid = SweepGrid(
            vmax_mps=tuple(vmax[i] for i in idx),
            amax_ratio=AMAX_RATIO,
            compensation=(remedy,),
            engine="analytic",
            tail_s=0.1,
            **_damping(damping),
            **errors,
        )
        for i, row in zip(idx, run_sweep(grid), strict=True):
            out[i] = row["max_norm_error_m"]
    return out


def frontier(
    n_grid: int = 25,
    bisections: int = 6,
    damping: str | None = None,
    remedies: tuple[str, ...] = REMEDIES,
    perturbation: str = "nominal",
) -> Frontier:
    """Search, per remedy and tolerance, the largest v_max whose max ‖Δp‖ stays within it.

    ``perturbation`` (a key of :data:`PERTURBATIONS` without payload) sets the controller's
    model error.

    A geometric grid over :data:`SEARCH_VMAX` brackets the first crossing; bisection on v_max,
    all brackets in one batch per round, narrows it to (grid ratio)^(1/2^bisections).
    """
    from agrosim.checks import joint_speed_excess
    from agrosim.model import load_parameters
    from agrosim.scenario import Scenario

    errors, payload = PERTURBATIONS[perturbation]
    if payload:
        raise ValueError("the frontier takes controller-model errors, not a payload")
    v = np.geomspace(*SEARCH_VMAX, n_grid)
    remedies = list(remedies)  # type: ignore[assignment]
    flat = _errors(
        [float(x) for x in v for _ in remedies], list(remedies) * n_grid, damping, errors
    )
    err = {r: np.array(flat[i :: len(remedies)]) for i, r in enumerate(remedies)}
    brackets: dict[tuple[str, float], tuple[float, float]] = {}
    limit: dict[tuple[str, float], float | None] = {}
    for r in remedies:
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
        errs = _errors(mids, [k[0] for k in keys], damping, errors)
        for k, mid, e in zip(keys, mids, errs, strict=True):
            lo, hi = brackets[k]
            brackets[k] = (mid, hi) if e <= k[1] else (lo, mid)
    for k, (lo, _) in brackets.items():
        limit[k] = lo
    arm = load_parameters()
    speed_limit = None
    for x in v:
        s = Scenario(vmax_mps=float(x), amax_mps2=AMAX_RATIO * float(x))
        if joint_speed_excess(arm, s):
            speed_limit = float(x)
            break
    return Frontier(v, err, limit, speed_limit)


def plot_frontier(f: Frontier, path: Any) -> None:
    """Max ‖Δp‖ against v_max per remedy, log–log, with the tolerances and the frontier."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.8), layout="constrained")
    for r, e in f.error_m.items():
        ax.loglog(f.vmax_mps, 1e3 * np.maximum(e, 1e-9), "o-", ms=3, label=r)
    for tol in TOLERANCES_M:
        ax.axhline(1e3 * tol, color="0.5", lw=0.8, ls="--")
        ax.text(f.vmax_mps[0], 1e3 * tol * 1.08, f"{1e3 * tol:g} mm", fontsize=8, color="0.3")
    if f.joint_speed_limit_mps:
        ax.axvline(f.joint_speed_limit_mps, color="r", lw=0.8, ls=":")
        ax.text(
            f.joint_speed_limit_mps * 1.02,
            ax.get_ylim()[0] * 2,
            "a joint > 2π rad/s",
            color="r",
            fontsize=8,
            rotation=90,
        )
    ax.set_xlabel("v_max [m/s]   (a_max = 5 s⁻¹ · v_max, Table 1's path)")
    ax.set_ylabel("max ‖Δp‖ over the motion [mm]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(title="compensation", fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)

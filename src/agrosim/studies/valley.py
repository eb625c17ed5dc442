"""How well the published maxima pin the drives down: the fit's misfit valley, and its modes.

The fit (:func:`agrosim.studies.factorial.fit_drives`) finds one (k, c). Its misfit — the largest
|relative difference| of the three max |Δp_z| from the paper's — is mapped here over k and the
damper's lag c/k around the fit: a grid of :data:`agrosim.choices.FIT_VALLEY_GRID` points, each
the three Table 1 variants on the batched engine (one batch), with the fit's scenario choices
and equations. Each variant's relative difference is a smooth function of (ln k, c/k) there, so it
is interpolated by a bicubic spline (``scipy.interpolate.RectBivariateSpline``) onto a fine grid;
the misfit is their largest magnitude. Every reproduction checks the interpolation by running the
extreme points of each reported region directly (:attr:`Valley.check_error`).

Why a valley: the quasi-steady error is −J K⁻¹(G + M q̈ + h) − J (c/k) q̇ (absolute damper), a
static and inertial part ∝ 1/k plus a damper part ∝ c/k · speed; variants II and III, fast,
fix c/k, and only variant I's sag fixes k.

The modes at the fit (:func:`fit_modes`) are the linearised modes of the paper's drives
(:func:`agrosim.physics.modes.paper_drive_modes`) at the path's two ends.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agrosim.choices import (
    FIT_MISFIT_LEVELS,
    FIT_VALLEY_FINE,
    FIT_VALLEY_GRID,
    FIT_VALLEY_LAG_SPAN,
    FIT_VALLEY_STIFFNESS_SPAN,
    PAPER_MAX_DZ_M,
    Equations,
)
from agrosim.model import ArmParameters
from agrosim.physics.modes import Mode, paper_drive_modes
from agrosim.scenario import TABLE1_VARIANTS, Scenario
from agrosim.studies.factorial import SCENARIO_FACTORS, ChoiceResult, table1_maxima

Array = NDArray[np.float64]
JOINTS = ("θ1 (base)", "θ2 (shoulder)", "θ3 (elbow)")
"""Names of the joints, for a mode's dominant joint."""


@dataclass(frozen=True)
class Region:
    """Where the misfit is at most ``level``: the extent of that region in k and in c/k.

    A bound is ``None`` where the region reaches the edge of the valley's grid (open there).
    """

    level: float
    """Misfit level [1]."""
    stiffness_nm_per_rad: tuple[float | None, float | None]
    """Smallest and largest k in the region [N·m/rad]."""
    lag_s: tuple[float | None, float | None]
    """Smallest and largest c/k in the region [s]."""


@dataclass(frozen=True)
class Valley:
    """The fit's misfit over k and c/k, and how tightly it pins each down."""

    choice: dict[str, Any]
    """Scenario choices and equations of every run (the fit's)."""
    stiffness_nm_per_rad: Array
    """The simulated grid's k (n_k,) [N·m/rad]."""
    lag_s: Array
    """The simulated grid's c/k (n_l,) [s]."""
    rel_diff: Array
    """(ours − paper) / paper of max |Δp_z| per variant on the simulated grid, (n_k, n_l, 3)."""
    fine_stiffness_nm_per_rad: Array
    """The fine grid's k (m,) [N·m/rad]."""
    fine_lag_s: Array
    """The fine grid's c/k (m,) [s]."""
    fine_misfit: Array
    """Interpolated misfit on the fine grid, (m, m) [1]."""
    fit_stiffness_nm_per_rad: float
    """The fit's k [N·m/rad]."""
    fit_lag_s: float
    """The fit's c/k [s]."""
    fit_misfit: float
    """The fit's misfit, simulated [1]."""
    regions: tuple[Region, ...]
    """The regions at :data:`agrosim.choices.FIT_MISFIT_LEVELS`."""
    check_error: float
    """Largest |interpolated − simulated misfit| at the regions' extreme points [1]."""

    def region(self, level: float) -> Region:
        """The region at ``level`` (one of :data:`agrosim.choices.FIT_MISFIT_LEVELS`)."""
        return next(r for r in self.regions if r.level == level)

    def summary(self) -> dict[str, Any]:
        """The JSON-ready figures of ``summary.json``."""
        return {
            "choice": self.choice,
            "fit_stiffness_nm_per_rad": self.fit_stiffness_nm_per_rad,
            "fit_lag_s": self.fit_lag_s,
            "fit_misfit": self.fit_misfit,
            "regions": [
                {
                    "misfit": r.level,
                    "stiffness_nm_per_rad": list(r.stiffness_nm_per_rad),
                    "lag_s": list(r.lag_s),
                }
                for r in self.regions
            ],
            "grid": {
                "stiffness_nm_per_rad": [float(x) for x in self.stiffness_nm_per_rad],
                "lag_s": [float(x) for x in self.lag_s],
            },
            "interpolation_check_error": self.check_error,
        }


def _misfits(
    model: str | Path | None, base: Scenario, equations: Equations, k: Array, lag: Array
) -> Array:
    """(ours − paper) / paper of max |Δp_z| per variant for paired (k, c/k), (n, 3)."""
    bases = [
        replace(base, stiffness_nm_per_rad=float(ki), damping_nms_per_rad=float(ki * li))
        for ki, li in zip(k, lag, strict=True)
    ]
    paper = np.array([PAPER_MAX_DZ_M[v] for v in TABLE1_VARIANTS])
    return np.array([m[:, 2] / paper - 1.0 for m in table1_maxima(model, bases, equations)])


def _bound(i: int, grid: Array) -> float | None:
    """``grid[i]``, or ``None`` at the grid's edge (the region is open there)."""
    return None if i in (0, grid.size - 1) else float(grid[i])


def fit_valley(model: str | Path | None, fit: ChoiceResult) -> Valley:
    """Map the misfit around ``fit`` over k and c/k, and the regions within each misfit level."""
    from scipy.interpolate import RectBivariateSpline

    base = Scenario(**{c.name: fit.choice[c.name] for c in SCENARIO_FACTORS})
    equations: Equations = fit.choice["equations"]
    k0 = float(fit.choice["stiffness_nm_per_rad"])
    lag0 = float(fit.choice["damping_nms_per_rad"]) / k0
    nk, nl = FIT_VALLEY_GRID
    ks = k0 * np.geomspace(*FIT_VALLEY_STIFFNESS_SPAN, nk)
    lags = lag0 * np.linspace(*FIT_VALLEY_LAG_SPAN, nl)
    kk, ll = np.meshgrid(ks, lags, indexing="ij")
    rel = _misfits(model, base, equations, kk.ravel(), ll.ravel()).reshape(nk, nl, 3)
    splines = [RectBivariateSpline(np.log(ks), lags, rel[:, :, v]) for v in range(3)]
    fk = np.geomspace(ks[0], ks[-1], FIT_VALLEY_FINE)
    fl = np.linspace(lags[0], lags[-1], FIT_VALLEY_FINE)
    misfit = np.max([np.abs(s(np.log(fk), fl)) for s in splines], axis=0)

    regions, extremes = [], []
    for level in FIT_MISFIT_LEVELS:
        inside = misfit <= level
        rows, cols = np.flatnonzero(inside.any(axis=1)), np.flatnonzero(inside.any(axis=0))
        if rows.size == 0:
            regions.append(Region(level, (None, None), (None, None)))
            continue
        regions.append(
            Region(
                level,
                (_bound(int(rows[0]), fk), _bound(int(rows[-1]), fk)),
                (_bound(int(cols[0]), fl), _bound(int(cols[-1]), fl)),
            )
        )
        for i in (rows[0], rows[-1]):
            j = int(np.argmin(np.where(inside[i], misfit[i], np.inf)))
            extremes.append((int(i), j))
        for j in (cols[0], cols[-1]):
            i = int(np.argmin(np.where(inside[:, j], misfit[:, j], np.inf)))
            extremes.append((i, int(j)))
    check = 0.0
    if extremes:
        ii, jj = np.array(extremes).T
        direct = np.abs(_misfits(model, base, equations, fk[ii], fl[jj])).max(axis=1)
        check = float(np.abs(direct - misfit[ii, jj]).max())
    return Valley(
        dict(fit.choice),
        ks,
        lags,
        rel,
        fk,
        fl,
        misfit,
        k0,
        lag0,
        fit.worst_rel,
        tuple(regions),
        check,
    )


@dataclass(frozen=True)
class PoseModes:
    """The linearised modes of the arm at rest at one pose, for one pair of drive values."""

    pose: str
    """``start`` or ``end`` of Table 1's path."""
    stiffness_nm_per_rad: float
    """k of every drive [N·m/rad]."""
    damping_nms_per_rad: float
    """c of every drive [N·m·s/rad]."""
    modes: tuple[Mode, ...]
    """The modes, by natural frequency (:func:`agrosim.physics.modes.quadratic_modes`)."""

    def summary(self) -> dict[str, Any]:
        """JSON-ready: each mode's dominant joint, frequencies and damping ratio."""
        return {
            "pose": self.pose,
            "stiffness_nm_per_rad": self.stiffness_nm_per_rad,
            "damping_nms_per_rad": self.damping_nms_per_rad,
            "modes": [
                {
                    "joint": dominant_joint(m),
                    "f_n_hz": m.f_n_hz,
                    "f_d_hz": m.f_d_hz,
                    "zeta": m.zeta,
                    "overdamped": m.overdamped,
                }
                for m in self.modes
            ],
        }


def dominant_joint(mode: Mode) -> str:
    """The joint with the largest share of the mode's shape (:data:`JOINTS`)."""
    return JOINTS[int(np.argmax(np.abs(mode.shape)))]


def half_period_ratio(zeta: float) -> float:
    """Amplitude ratio of successive opposite-sign peaks of a damped mode, e^(−πζ/√(1−ζ²)) [1].

    The logarithmic decrement over one period is 2πζ/√(1 − ζ²) (Inman, *Engineering Vibration*,
    §1.6); half a period takes half of it. 0 for ζ ≥ 1 (no second peak).
    """
    if zeta >= 1.0:
        return 0.0
    return float(np.exp(-np.pi * zeta / np.sqrt(1.0 - zeta**2)))


def fit_modes(
    arm: ArmParameters, scenario: Scenario, stiffness: float, damping: float
) -> tuple[PoseModes, PoseModes]:
    """Modes with every drive at (``stiffness``, ``damping``), at rest at the path's start and end.

    The held command is the IK reference at t = 0 and at t = T (``scenario``'s path).
    """
    _, q, _, _ = scenario.reference(arm, np.array([0.0, scenario.duration_s]))
    return tuple(  # type: ignore[return-value]
        PoseModes(
            pose,
            stiffness,
            damping,
            paper_drive_modes(arm, q[i], stiffness=stiffness, damping=damping),
        )
        for i, pose in enumerate(("start", "end"))
    )

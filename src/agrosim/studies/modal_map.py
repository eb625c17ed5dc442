"""The arm's modal map: linearised modes along a path and over a vertical slice of the workspace.

Both hold the commanded pose, bring the arm to rest in static equilibrium under gravity and solve
its quadratic eigenvalue problem (:func:`agrosim.physics.modes.modes_at`): the frozen-pose modes
of the paper's drive, velocity terms of the moving arm ignored. Neither M(q) nor G(q) depends on
θ1 (the base axis is vertical), so the map of one vertical half-plane through the base axis is
the map of every one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim.choices import DEFAULT_BRANCH, MODAL_MAP_STEP_M, Branch
from agrosim.model import ArmParameters
from agrosim.physics.kinematics import inverse
from agrosim.physics.modes import Mode, ModeTable, modes_at, shape_summary
from agrosim.scenario.checks import SINGULAR_MARGIN_M
from agrosim.scenario.segments import ReferenceMotion

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PathModes:
    """Frozen-pose modes at sample times of a reference motion."""

    t_s: Array
    """Sample times (n,) [s]."""
    p_m: Array
    """Commanded P (n, 3) [m]."""
    table: ModeTable
    """The modes at each held command (rows as ``t_s``)."""


def modes_along(
    reference: ReferenceMotion,
    arm: ArmParameters,
    stiffness: ArrayLike,
    damping: ArrayLike,
    samples: int = 11,
) -> PathModes:
    """Modes at ``samples`` evenly spaced times of ``reference``, from its start to its end.

    Args:
        reference: The commanded motion (path and IK branch).
        arm: The arm (with any payload).
        stiffness: Drive stiffness k per joint [N·m/rad].
        damping: Drive damping c per joint [N·m·s/rad].
        samples: Number of poses, ≥ 2.
    """
    t = np.linspace(0.0, reference.duration_s, max(2, int(samples)))
    p, q_cmd, _, _ = reference.at(arm, t)
    return PathModes(t, p, modes_at(arm, q_cmd, stiffness, damping))


@dataclass(frozen=True)
class WorkspaceMap:
    """Natural frequencies over a grid of P in a vertical half-plane through the base axis."""

    theta1_rad: float
    """Azimuth of the half-plane [rad] (the modes do not depend on it)."""
    r_m: Array
    """Horizontal reaches (nr,) [m]: P = (r cos θ1, r sin θ1, z)."""
    z_m: Array
    """Heights (nz,) [m]."""
    f_n_hz: Array
    """Natural frequency of each mode (nz, nr, m) [Hz], lowest first; NaN where P is out of
    reach or within :data:`~agrosim.scenario.checks.SINGULAR_MARGIN_M` of a singular pose."""
    zeta: Array
    """Damping ratios (nz, nr, m) [1]."""
    f_d_hz: Array
    """Damped frequencies (nz, nr, m) [Hz]; 0 for an overdamped (real) root."""
    azimuthal: NDArray[np.bool_]
    """(nz, nr, m): the mode is the joint-1 swing."""

    def _lowest(self) -> tuple[Array, Array]:
        ringing = self.f_d_hz > 0  # NaN compares False: out of reach stays out
        first = np.argmax(ringing, axis=-1)[..., None]
        found = ringing.any(axis=-1)
        pick = [
            np.where(found, np.take_along_axis(a, first, -1)[..., 0], np.nan)
            for a in (self.f_n_hz, self.zeta)
        ]
        return pick[0], pick[1]

    @property
    def lowest_f_n_hz(self) -> Array:
        """Natural frequency of the lowest oscillating mode per grid point (nz, nr) [Hz]."""
        return self._lowest()[0]

    @property
    def lowest_zeta(self) -> Array:
        """Its damping ratio (nz, nr) [1]."""
        return self._lowest()[1]


def workspace_map(
    arm: ArmParameters,
    stiffness: ArrayLike,
    damping: ArrayLike,
    theta1_rad: float = 0.0,
    branch: Branch = DEFAULT_BRANCH,
    step_m: float = MODAL_MAP_STEP_M,
) -> WorkspaceMap:
    """Modes over the reachable half-disc of the slice at azimuth θ1, on a square grid.

    The grid covers reaches r ∈ (0, l2 + l3] and heights λ1 ± (l2 + l3) with spacing ``step_m``;
    each reachable point is solved by IK (eqs 7–9, ``branch``) and linearised at rest.

    Args:
        arm: The arm.
        stiffness: Drive stiffness k per joint [N·m/rad].
        damping: Drive damping c per joint [N·m·s/rad].
        theta1_rad: Azimuth of the slice [rad].
        branch: IK branch.
        step_m: Grid spacing [m].
    """
    reach = arm.l2 + arm.l3
    r = np.arange(step_m, reach + 1e-9, step_m)
    z = arm.lambda1 + np.arange(-reach, reach + 1e-9, step_m)
    rr, zz = np.meshgrid(r, z)
    dist = np.hypot(rr, zz - arm.lambda1)
    inner = abs(arm.l2 - arm.l3)
    ok = (
        (dist <= reach - SINGULAR_MARGIN_M)
        & (dist >= inner + SINGULAR_MARGIN_M)
        & (rr >= SINGULAR_MARGIN_M)
    )
    p = np.stack([rr * np.cos(theta1_rad), rr * np.sin(theta1_rad), zz], axis=-1)[ok]
    table = modes_at(arm, inverse(arm, p, branch), stiffness, damping)
    m = table.f_n_hz.shape[1]
    f = np.full((*rr.shape, m), np.nan)
    zeta, f_d = np.full_like(f, np.nan), np.full_like(f, np.nan)
    az = np.zeros(f.shape, dtype=bool)
    f[ok], zeta[ok], f_d[ok], az[ok] = table.f_n_hz, table.zeta, table.f_d_hz, table.azimuthal
    return WorkspaceMap(float(theta1_rad), r, z, f, zeta, f_d, az)


def mode_rows(modes: tuple[Mode, ...]) -> list[dict[str, Any]]:
    """Modes as JSON-ready rows: frequencies, damping, eigenvalue and shape."""
    return [
        {
            "f_n_hz": m.f_n_hz,
            "f_d_hz": m.f_d_hz,
            "zeta": m.zeta,
            "decay_per_s": m.decay_per_s,
            "overdamped": m.overdamped,
            "eigenvalue": [m.eigenvalue.real, m.eigenvalue.imag],
            "shape_real": m.shape.real.tolist(),
            "shape_imag": m.shape.imag.tolist(),
            "shape": shape_summary(m),
        }
        for m in modes
    ]


def _finite(a: Array) -> list[Any]:
    return [[None if not np.isfinite(x) else float(x) for x in row] for row in a]


def map_summary(wmap: WorkspaceMap) -> dict[str, Any]:
    """The workspace map as JSON-ready data (NaN as ``null``)."""
    low = wmap.lowest_f_n_hz
    return {
        "theta1_rad": wmap.theta1_rad,
        "r_m": wmap.r_m.tolist(),
        "z_m": wmap.z_m.tolist(),
        "lowest_f_n_hz": _finite(low),
        "lowest_zeta": _finite(wmap.lowest_zeta),
        "lowest_f_n_range_hz": [float(np.nanmin(low)), float(np.nanmax(low))],
    }


def path_summary(pm: PathModes) -> dict[str, Any]:
    """Modes along a path as JSON-ready data (NaN as ``null``)."""
    tab = pm.table
    return {
        "t_s": pm.t_s.tolist(),
        "p_m": pm.p_m.tolist(),
        "q_cmd_rad": tab.q_cmd.tolist(),
        "q_eq_rad": tab.q_eq.tolist(),
        "f_n_hz": _finite(tab.f_n_hz),
        "f_d_hz": _finite(tab.f_d_hz),
        "zeta": _finite(tab.zeta),
        "joint1_swing": tab.azimuthal.tolist(),
    }

"""Every figure agrosim draws, as files (matplotlib's Agg backend, no display).

The error against time (like the paper's Figs 2–4), the speed–accuracy frontier, a sweep's
error against speed and its heat map, the workspace map of the lowest mode, the input
shapers' robustness, and the two-inertia drive's gap to the paper's drive. Figures are built
with matplotlib's object API (``Figure``), without pyplot's global state and import cost; a time
series longer than the figure is wide is drawn as its envelope (each pixel column's minimum and
maximum), which looks the same and keeps drawing time and memory independent of the run's
length.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure

from agrosim.choices import AMAX_PER_VMAX_PER_S, TOLERANCES_M
from agrosim.engines.base import SimulationResult

if TYPE_CHECKING:  # the studies (and scipy) are not needed to draw a run's errors
    from agrosim.studies.modal_map import WorkspaceMap
    from agrosim.studies.robustness import Frontier
    from agrosim.studies.shaping import ShapingStudy
    from agrosim.studies.sweep import SweepGrid
    from agrosim.studies.valley import Valley

AXES = ("x", "y", "z")
STYLES = {"mujoco": "-", "analytic": "--"}
ENVELOPE_BINS = 1200
"""Time bins of a drawn time series: more samples than this are drawn as per-bin min and max."""


def envelope(t: np.ndarray, y: np.ndarray, bins: int = ENVELOPE_BINS) -> tuple[np.ndarray, ...]:
    """(t, y) as drawn: unchanged up to ``2 bins`` samples, else each bin's min and max.

    In time order, so that no peak is lost.
    """
    n = t.size
    if n <= 2 * bins:
        return t, y
    edges = np.linspace(0, n, bins + 1).astype(int)
    lo = np.minimum.reduceat(y, edges[:-1])
    hi = np.maximum.reduceat(y, edges[:-1])
    ts = np.repeat(t[edges[:-1]], 2)
    ys = np.column_stack([lo, hi]).ravel()
    return ts, ys


FIXED_MARGINS = {"left": 0.11, "right": 0.98, "bottom": 0.12, "top": 0.96}
"""Margins of the one-panel figures of ``reproduce`` [figure fractions]: fixed, since a
constrained layout draws a figure two or three times over."""


def plot_errors(results: SimulationResult | Sequence[SimulationResult], path: Path) -> None:
    """Plot Δp_x, Δp_y, Δp_z [mm] against time [s], one panel per axis, runs overlaid.

    The end of the motion (T) is marked; after it the arm settles at the end point.
    """
    runs = [results] if isinstance(results, SimulationResult) else list(results)
    fig = Figure(figsize=(7.5, 6.5))
    # Fixed margins: a constrained layout would draw the figure twice (this is on every run).
    fig.subplots_adjust(left=0.1, right=0.98, top=0.94, bottom=0.08, hspace=0.15)
    axes = fig.subplots(3, 1, sharex=True)
    for r in runs:
        label = f"{r.engine} ({r.scenario.name}, {r.scenario.damper})"
        error = r.error
        for i, ax in enumerate(axes):
            t, y = envelope(r.t, 1e3 * error[:, i])
            ax.plot(t, y, STYLES.get(r.engine, "-"), lw=1.2, label=label)
    T = runs[0].duration_s
    for i, ax in enumerate(axes):
        ax.axvline(T, color="0.5", lw=0.8, ls=":")
        ax.set_ylabel(f"Δp_{AXES[i]} [mm]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    axes[-1].set_xlabel("t [s]  (dotted: end of motion T)")
    s = runs[0].scenario
    fig.suptitle(
        f"Positioning error of P, variant {s.name}: v_max = {s.vmax_mps:g} m/s, "
        f"a_max = {s.amax_mps2:g} m/s²",
        fontsize=10,
    )
    fig.savefig(path, dpi=120)


def plot_frontier(f: Frontier, path: Any) -> None:
    """Max ‖Δp‖ against v_max per compensation, log–log, with the tolerances."""
    fig = Figure(figsize=(7.5, 4.8))
    fig.subplots_adjust(**FIXED_MARGINS)
    ax = fig.subplots()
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
            f"a joint > 2π rad/s from {f.joint_speed_limit_mps:.3f} m/s",
            color="r",
            fontsize=8,
            rotation=90,
        )
    ax.set_xlabel(f"v_max [m/s]   (a_max = {AMAX_PER_VMAX_PER_S:g} s⁻¹ · v_max, Table 1's path)")
    ax.set_ylabel("max ‖Δp‖ over the motion [mm]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(title="compensation", fontsize=8)
    fig.savefig(path, dpi=120)


def plot_valley(valley: Valley, path: Any) -> None:
    """The fit's misfit over k and c/k (interpolated), its misfit levels, grid and fit."""
    from agrosim.choices import FIT_MISFIT_LEVELS

    fig = Figure(figsize=(7.5, 4.8))
    fig.subplots_adjust(**FIXED_MARGINS)
    ax = fig.subplots()
    every = 2  # every other point of the fine grid is enough for the eye
    k = 1e-3 * valley.fine_stiffness_nm_per_rad[::every]
    lag = 1e3 * valley.fine_lag_s[::every]
    pct = 100 * valley.fine_misfit[::every, ::every].T
    filled = ax.contourf(k, lag, pct, levels=np.linspace(0, max(20, pct.min() + 1), 21))
    fig.colorbar(filled, ax=ax, label="misfit: largest |max Δp_z vs paper| [%]")
    lines = ax.contour(k, lag, pct, levels=[100 * x for x in FIT_MISFIT_LEVELS], colors="w")
    ax.clabel(lines, fmt=lambda x: f"{x:g} %", fontsize=8)
    kk, ll = np.meshgrid(1e-3 * valley.stiffness_nm_per_rad, 1e3 * valley.lag_s, indexing="ij")
    ax.plot(kk.ravel(), ll.ravel(), "k.", ms=3, label="simulated grid")
    ax.plot(
        1e-3 * valley.fit_stiffness_nm_per_rad, 1e3 * valley.fit_lag_s, "r*", ms=10, label="fit"
    )
    ax.set_xlabel("drive stiffness k [kN·m/rad]")
    ax.set_ylabel("damper lag c/k [ms]")
    ax.legend(fontsize=8, loc="upper left")
    fig.savefig(path, dpi=120)


def plot_sweep(
    rows: list[dict[str, Any]], grid: SweepGrid, out: Path, heatmap: tuple[str, str] | None = None
) -> list[str]:
    """``errors_vs_speed.png`` and, over two swept parameters, ``heatmap.png``; returns names."""
    written = []
    others = [n for n in grid.swept if n != "vmax_mps"]
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(_value(r, n) for n in others), []).append(r)
    fig = Figure(figsize=(12, 3.8), layout="constrained")
    axes = fig.subplots(1, 3, sharex=True)
    for key, rs in list(groups.items())[:12]:
        rs = sorted(rs, key=lambda r: r["vmax_mps"])
        label = ", ".join(f"{n}={v}" for n, v in zip(others, key, strict=True)) or None
        for ax, a in zip(axes, "xyz", strict=True):
            ax.plot(
                [r["vmax_mps"] for r in rs],
                [1e3 * r[f"max_abs_error_{a}_m"] for r in rs],
                "o-",
                label=label,
            )
    for ax, a in zip(axes, "xyz", strict=True):
        ax.set_xlabel("v_max [m/s]")
        ax.set_ylabel(f"max |Δp_{a}| over the motion [mm]")
        ax.grid(alpha=0.3)
    if others:
        axes[0].legend(fontsize=7)
    fig.savefig(out / "errors_vs_speed.png", dpi=110)
    written.append("errors_vs_speed.png")
    pair = heatmap or (tuple(grid.swept[:2]) if len(grid.swept) >= 2 else None)
    if pair is not None:
        a, b = pair
        xs = sorted({_value(r, a) for r in rows}, key=_order)
        ys = sorted({_value(r, b) for r in rows}, key=_order)
        z = np.full((len(ys), len(xs)), np.nan)
        for r in rows:
            i, j = ys.index(_value(r, b)), xs.index(_value(r, a))
            worst = 1e3 * max(r[f"max_abs_error_{x}_m"] for x in "xyz")
            z[i, j] = worst if np.isnan(z[i, j]) else max(z[i, j], worst)
        fig = Figure(figsize=(6.5, 5), layout="constrained")
        ax = fig.subplots()
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
        for (i, j), val in np.ndenumerate(z):
            ax.text(j, i, f"{val:.1f}", ha="center", va="center", color="w", fontsize=8)
        ax.set_xticks(range(len(xs)), [str(x) for x in xs], rotation=45)
        ax.set_yticks(range(len(ys)), [str(y) for y in ys])
        ax.set_xlabel(a)
        ax.set_ylabel(b)
        fig.colorbar(im, label="max over axes of max |Δp| over the motion [mm]")
        fig.savefig(out / "heatmap.png", dpi=110)
        written.append("heatmap.png")
    return written


def _value(row: dict[str, Any], name: str) -> Any:
    if name in ("start_m", "end_m"):
        p = name[:-2]
        return tuple(row[f"{p}_{a}_m"] for a in "xyz")
    return row[name]


def _order(x: Any) -> tuple[int, Any]:
    """Numbers in numeric order, anything else after them in text order."""
    return (0, x) if isinstance(x, (int, float)) else (1, str(x))


def plot_limit(rows: list[dict[str, Any]], path: Path) -> None:
    """The gap between the two-inertia drive and the paper's against K_p, log–log, per reading.

    A dotted line of slope −1 through each reading's stiffest point shows the 1/K_p law.
    """
    fig = Figure(figsize=(7.0, 4.6))
    fig.subplots_adjust(**FIXED_MARGINS)
    ax = fig.subplots()
    for reading in dict.fromkeys(r["reading"] for r in rows):
        sel = [r for r in rows if r["reading"] == reading]
        kp = np.array([r["motor_kp_nm_per_rad"] for r in sel])
        gap = np.array([r["gap_m"] for r in sel])
        (line,) = ax.loglog(kp, 1e6 * gap, "o-", label=f"{reading} damper reading")
        ax.loglog(kp, 1e6 * gap[-1] * kp[-1] / kp, ":", color=line.get_color(), lw=1)
    ax.set_xlabel("motor loop stiffness K_p [N·m/rad]   (B = B0·K_p0/K_p, K_d fixed)")
    ax.set_ylabel("max_t |Δp_two-inertia − Δp_paper| [µm]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(title="dotted: ∝ 1/K_p", fontsize=8)
    fig.savefig(path, dpi=120)


def plot_workspace_map(
    wmap: WorkspaceMap, path: Path, trace_rz: np.ndarray | None = None, title: str | None = None
) -> None:
    """The lowest oscillating mode's natural frequency over a vertical slice of the workspace.

    Args:
        wmap: The map (:func:`agrosim.studies.modal_map.workspace_map`).
        path: The PNG to write.
        trace_rz: Optional (n, 2) trace of a path as (reach r [m], height z [m]), drawn in red.
        title: Figure title; default names the slice.
    """
    fig = Figure(figsize=(6.4, 6.8), layout="constrained")
    ax = fig.subplots()
    low = wmap.lowest_f_n_hz
    mesh = ax.pcolormesh(wmap.r_m, wmap.z_m, low, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label="lowest natural frequency f_n [Hz]")
    if np.isfinite(low).sum() > 3:
        cs = ax.contour(wmap.r_m, wmap.z_m, low, colors="w", linewidths=0.6, levels=8)
        ax.clabel(cs, fontsize=7, fmt="%.1f")
    if trace_rz is not None:
        ax.plot(trace_rz[:, 0], trace_rz[:, 1], "r-", lw=2, label="path (r, z)")
        ax.plot(*trace_rz[-1], "ro", ms=5)
        ax.legend(loc="lower right", fontsize=8)
    ax.set_xlabel("horizontal reach r [m]")
    ax.set_ylabel("height z [m]")
    ax.set_aspect("equal")
    ax.grid(alpha=0.2)
    ax.set_title(
        title or "lowest mode of the arm at rest, any vertical half-plane through the base axis",
        fontsize=9,
    )
    fig.savefig(path, dpi=110)


def plot_shaping_robustness(study: ShapingStudy, path: Path) -> None:
    """Residual vibration after braking against the controller's frequency error, per remedy.

    Left: the lowest mode's V, theory (lines, Singer & Seering) and measured (markers); right:
    the whole ring after braking, max ‖Δp − c0‖ over the tail, against the unshaped run's.
    """
    from agrosim.studies.shaping import FEEDFORWARD

    fig = Figure(figsize=(11.5, 4.6))
    fig.subplots_adjust(left=0.065, right=0.99, bottom=0.12, top=0.88, wspace=0.2)
    axes = fig.subplots(1, 2)
    d = 100 * np.asarray(study.errors)
    for i, (name, runs) in enumerate(study.robustness.items()):
        color = "k" if name == FEEDFORWARD else f"C{i}"
        label = name if name == FEEDFORWARD else runs[0].label.split(":")[-1].upper()
        if name in study.theory:
            axes[0].plot(100 * study.theory_errors, study.theory[name][:, 0], "-", color=color)
        style = "s--" if name == FEEDFORWARD else "o"
        axes[0].plot(d, [r.measured[0] for r in runs], style, color=color, ms=4, label=label)
        axes[1].plot(
            d,
            [r.ring_ratio for r in runs],
            style + ("" if name == FEEDFORWARD else "-"),
            color=color,
            ms=4,
            lw=0.8,
            label=label,
        )
    for ax in axes:
        ax.set_xlabel("controller's frequency error δ [%]  (its drive stiffness (1 + δ)² k)")
        ax.set_yscale("log")
        ax.set_ylim(1e-4, 2)
        ax.grid(alpha=0.3, which="both")
    axes[0].axhline(study.v_tol, color="0.4", lw=0.8, ls=":")
    axes[0].set_ylabel("lowest mode's residual vibration V (shaped / unshaped)")
    axes[0].set_title("lowest mode: theory (lines) and measured (markers)", fontsize=9)
    axes[1].set_ylabel("ring after braking, max ‖Δp − c0‖ (against unshaped)")
    axes[1].set_title("the whole ring (all three modes), measured", fontsize=9)
    axes[0].legend(fontsize=8, ncol=2)
    fig.suptitle(
        f"Variant {study.variant}: shapers and the feedforward with a wrong model", fontsize=10
    )
    fig.savefig(path, dpi=110)

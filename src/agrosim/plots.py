"""Figures like the paper's Figs 2–4: the positioning error Δp against time."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display needed
import matplotlib.pyplot as plt

from agrosim.result import SimulationResult

AXES = ("x", "y", "z")
STYLES = {"mujoco": "-", "analytic": "--"}


def plot_errors(results: SimulationResult | Sequence[SimulationResult], path: Path) -> None:
    """Plot Δp_x, Δp_y, Δp_z [mm] against time [s], one panel per axis, runs overlaid.

    The end of the motion (T) is marked; after it the arm settles at the end point.
    """
    runs = [results] if isinstance(results, SimulationResult) else list(results)
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 6.5), sharex=True, layout="constrained")
    for r in runs:
        label = f"{r.engine} ({r.scenario.name}, {r.scenario.damping})"
        for i, ax in enumerate(axes):
            ax.plot(r.t, 1e3 * r.error[:, i], STYLES.get(r.engine, "-"), lw=1.2, label=label)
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
    plt.close(fig)

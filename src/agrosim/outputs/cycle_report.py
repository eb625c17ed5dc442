"""A pick cycle's files: ``cycle.json``, ``timeseries.csv``, the plot and the render.

``cycle.json`` is :func:`~agrosim.studies.cycle.cycle_summary`; the plot shows ‖Δp‖ over both
planners' cycles; the render (on request) is agrosim's cycle.

``timeseries.csv`` is agrosim's whole cycle on MuJoCo, sampled every 1 ms, with the columns of
``agrosim simulate`` (:data:`~agrosim.outputs.files.TIMESERIES_COLUMNS`: the drive command
``theta_cmd*`` as the drives are commanded — the feedforward's, not the IK reference) and the
``phase`` of each sample (:data:`agrosim.choices.CYCLE_PHASES`).
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only; no display needed
import matplotlib.pyplot as plt
import numpy as np

from agrosim.outputs.files import TIMESERIES_COLUMNS, staged_output, write_json
from agrosim.studies.cycle import CycleStudy, PlanCheck, cycle_summary

CYCLE_FILES = ("cycle.json", "timeseries.csv", "cycle_errors.png")
"""What ``agrosim cycle --out`` writes (and, with ``--render``, the render's files)."""
CYCLE_COLUMNS = (*TIMESERIES_COLUMNS, "phase")
"""Columns of a cycle's ``timeseries.csv``."""
SHADE = {"dwell": ("tab:green", 0.25), "approach": ("tab:orange", 0.18)}
"""Colour and opacity of each kind of window in the plot."""
FLOOR_M = 1e-9
"""‖Δp‖ below this is drawn at it on the log axis [m]."""


def write_cycle_timeseries(path: Path, check: PlanCheck, engine: str = "mujoco") -> None:
    """Write a checked plan's cycle on ``engine`` as CSV with :data:`CYCLE_COLUMNS`."""
    r = check.results[engine]
    phase = check.plan.reference.label_at(r.t)
    table = np.column_stack([r.t, r.p_cmd, r.p, r.error, r.q_cmd, r.q])
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CYCLE_COLUMNS)
        for row, ph in zip(table, phase, strict=True):
            w.writerow([*(repr(float(x)) for x in row), str(ph)])


def plot_cycle_errors(study: CycleStudy, path: Path) -> None:
    """‖Δp‖ over each planner's cycle (MuJoCo), dwells and approach lines shaded, tolerance."""
    checks = (study.agrosim, study.baseline)
    tol = study.task.tolerance_m
    end = max(c.plan.duration_s for c in checks)
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True, sharey=True, layout="constrained")
    for ax, c in zip(axes, checks, strict=True):
        for w in c.windows:
            colour, alpha = SHADE[w.kind]
            ax.axvspan(w.start_s, w.end_s, color=colour, alpha=alpha, lw=0)
        for name, style in (("mujoco", "-"), ("analytic", "--")):
            r = c.results[name]
            e = np.maximum(np.linalg.norm(r.error, axis=-1), FLOOR_M)
            ax.semilogy(r.t, 1e3 * e, style, lw=1.0, label=name)
        ax.axhline(1e3 * tol, color="r", lw=1.0, ls=":", label=f"tolerance {1e3 * tol:g} mm")
        ax.axvline(c.plan.duration_s, color="0.4", lw=0.8)
        ax.set_ylabel("‖Δp‖ [mm]")
        ax.set_title(
            f"{c.plan.planner}: cycle {c.plan.duration_s:.3f} s, "
            f"{c.plan.time_per_fruit_s:.3f} s per fruit ({c.plan.scenario.compensation} command)",
            fontsize=9,
        )
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=8, loc="upper right")
    axes[-1].set_xlim(0, end)
    axes[-1].set_xlabel("t [s]   (shaded: dwell green, approach line orange)")
    fig.suptitle(
        f"Distance of P from its commanded point over the pick cycle, {study.task.n_fruits} fruits",
        fontsize=10,
    )
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_cycle(
    out: str | Path, study: CycleStudy, render: Any = None
) -> tuple[dict[str, Any], list[str]]:
    """Write ``cycle.json``, ``timeseries.csv``, ``cycle_errors.png`` (and the render) into ``out``.

    Args:
        out: The folder (written all or nothing).
        study: The checked plans.
        render: :class:`~agrosim.outputs.render.RenderSettings` to render agrosim's cycle
            (``None``: no render).

    Returns:
        (the summary written to ``cycle.json``, the names of the files written).
    """
    summary = cycle_summary(study)
    names = list(CYCLE_FILES)
    if render is not None:  # refused before anything is written
        from agrosim.choices import SAMPLE_PERIOD_S
        from agrosim.outputs.render import frame_count, memory_bytes
        from agrosim.scenario.budget import check_memory

        end_s = study.agrosim.built.end_time_s
        check_memory(
            memory_bytes(render, end_s, SAMPLE_PERIOD_S),
            f"a render of {frame_count(render, end_s)} frames at {render.width}×{render.height}",
        )
    with staged_output(out) as tmp:
        write_json(tmp / CYCLE_FILES[0], summary)
        write_cycle_timeseries(tmp / CYCLE_FILES[1], study.agrosim)
        plot_cycle_errors(study, tmp / CYCLE_FILES[2])
        if render is not None:
            from agrosim.outputs.render import render_run

            a = study.agrosim
            names += render_run(a.built, a.results["mujoco"], tmp, render)
    return summary, names

"""Parameter sweeps: a grid of cases, run in chunks on MuJoCo's rollout or the batched engine.

A :class:`SweepGrid` is the Cartesian product of the values given for each parameter. Cases are
sorted by duration and cut into chunks (each chunk one batched call, so padding is small); chunks
run in this process or as tasks on a Dask cluster. Only one row of maxima per case is kept.
"""

from __future__ import annotations

import csv
import itertools
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from agrosim.drives import DAMPING_READINGS, DEFAULT_DAMPING
from agrosim.engines import ENGINES
from agrosim.errors import ScenarioError
from agrosim.scenario import TABLE1_END_M, TABLE1_START_M, Scenario, read_toml

DEFAULT_CHUNK = {"mujoco": 32, "analytic": 64}
"""Cases per chunk: enough to fill every core, small enough to keep a chunk's buffers ~100 MB."""

Point = tuple[float, float, float]
VALUE_FIELDS = (
    "vmax_mps",
    "amax_mps2",
    "stiffness_nm_per_rad",
    "damping_nms_per_rad",
    "damping",
    "payload_kg",
    "compensation",
)
"""The grid's fields that take a list of scalar values (``start_m``, ``end_m`` take points)."""


@dataclass(frozen=True)
class SweepGrid:
    """The values of each swept parameter; the cases are their Cartesian product."""

    vmax_mps: tuple[float, ...]
    """Maximum speeds of P [m/s]."""
    amax_mps2: tuple[float, ...] | None = None
    """Maximum accelerations [m/s²]; or give ``amax_ratio``."""
    amax_ratio: float | None = None
    """a_max = ratio · v_max [1/s] (the paper's variants use 5)."""
    stiffness_nm_per_rad: tuple[float | None, ...] = (None,)
    """Drive stiffness values [N·m/rad] (``None``: the model's)."""
    damping_nms_per_rad: tuple[float | None, ...] = (None,)
    """Drive damping values [N·m·s/rad] (``None``: the model's)."""
    damping: tuple[str, ...] = (DEFAULT_DAMPING,)
    """Damper readings."""
    payload_kg: tuple[float, ...] = (0.0,)
    """Point masses at P [kg]."""
    start_m: tuple[Point, ...] = (TABLE1_START_M,)
    """Start points of P [m]."""
    end_m: tuple[Point, ...] = (TABLE1_END_M,)
    """End points of P [m]."""
    compensation: tuple[str, ...] = ("none",)
    """Drive command shaping remedies (:mod:`agrosim.compensation`)."""
    controller_mass_scale: float = 1.0
    controller_stiffness_scale: float = 1.0
    profile: str = "trapezoid"
    branch: str = "up"
    initial: str = "equilibrium"
    tail_s: float = 0.5
    engine: str = "mujoco"

    def __post_init__(self) -> None:
        if (self.amax_mps2 is None) == (self.amax_ratio is None):
            raise ScenarioError("give either amax values or --amax-ratio R (a_max = R·v_max)")
        if self.amax_ratio is not None and not (
            math.isfinite(self.amax_ratio) and self.amax_ratio > 0
        ):
            raise ScenarioError(f"amax ratio = {self.amax_ratio!r} 1/s must be finite and > 0")
        if self.engine not in ENGINES:
            raise ScenarioError(
                f"engine = {self.engine!r} is unknown; use one of {', '.join(ENGINES)}"
            )
        for name in (
            "vmax_mps",
            "stiffness_nm_per_rad",
            "damping_nms_per_rad",
            "damping",
            "payload_kg",
            "start_m",
            "end_m",
        ):
            if len(getattr(self, name)) == 0:
                raise ScenarioError(f"{name} needs at least one value")
        for d in self.damping:
            if d not in DAMPING_READINGS:
                raise ScenarioError(
                    f"damping = {d!r} is unknown; use one of {', '.join(DAMPING_READINGS)}"
                )
        for mp in self.payload_kg:
            if not (math.isfinite(mp) and mp >= 0):
                raise ScenarioError(f"payload = {mp!r} kg is not allowed; it must be finite, >= 0")

    @property
    def swept(self) -> list[str]:
        """Parameters with more than one value (the columns worth plotting against)."""
        names = [*VALUE_FIELDS, "start_m", "end_m"]
        return [n for n in names if getattr(self, n) is not None and len(getattr(self, n)) > 1]

    def cases(self) -> list[tuple[Scenario, float]]:
        """Every case as (scenario, payload [kg]), in grid order; each scenario is validated."""
        amaxes: Sequence[float | None] = self.amax_mps2 if self.amax_mps2 is not None else (None,)
        out: list[tuple[Scenario, float]] = []
        for v, a, k, c, d, mp, comp, p0, p1 in itertools.product(
            self.vmax_mps,
            amaxes,
            self.stiffness_nm_per_rad,
            self.damping_nms_per_rad,
            self.damping,
            self.payload_kg,
            self.compensation,
            self.start_m,
            self.end_m,
        ):
            amax = a if a is not None else float(self.amax_ratio) * v  # type: ignore[arg-type]
            s = Scenario(
                start_m=p0,
                end_m=p1,
                vmax_mps=v,
                amax_mps2=amax,
                stiffness_nm_per_rad=k,
                damping_nms_per_rad=c,
                damping=d,  # type: ignore[arg-type]
                tail_s=self.tail_s,
                branch=self.branch,  # type: ignore[arg-type]
                initial=self.initial,  # type: ignore[arg-type]
                profile=self.profile,
                compensation=comp,
                controller_mass_scale=self.controller_mass_scale,
                controller_stiffness_scale=self.controller_stiffness_scale,
                name=f"case {len(out)}",
            )
            out.append((s, float(mp)))
        return out


GRID_KEYS = {f.name for f in fields(SweepGrid)}


def load_grid(path: str | Path) -> SweepGrid:
    """Read a :class:`SweepGrid` from TOML; lists for swept values, scalars for fixed ones."""
    data = read_toml(path, "grid", GRID_KEYS)
    for key in VALUE_FIELDS:
        if key in data and not isinstance(data[key], list):
            data[key] = [data[key]]
    for key in ("start_m", "end_m"):
        if key in data:
            v = data[key]
            data[key] = [v] if v and not isinstance(v[0], list) else v
    try:
        return SweepGrid(
            **{  # type: ignore[arg-type]
                k: tuple(tuple(x) if isinstance(x, list) else x for x in v)
                if isinstance(v, list)
                else v
                for k, v in data.items()
            }
        )
    except TypeError as exc:
        raise ScenarioError(f"grid file {str(path)!r}: {exc}") from None


COLUMNS = (
    ["case", "engine", *VALUE_FIELDS]
    + [f"start_{a}_m" for a in "xyz"]
    + [f"end_{a}_m" for a in "xyz"]
    + ["profile", "branch", "initial", "tail_s", "duration_s"]
    + [f"max_abs_error_{a}_m" for a in "xyz"]
    + [f"max_abs_error_all_{a}_m" for a in "xyz"]
    + [f"final_error_{a}_m" for a in "xyz"]
    + ["max_norm_error_m"]
)
"""Columns of ``results.csv``: every parameter, then the maxima over the motion and over the
motion and tail, the error at the end, and the largest distance ‖Δp‖ over the motion."""


def run_chunk(
    engine: str,
    indexed_cases: list[tuple[int, Scenario, float]],
    model: str | None = None,
    nthread: int | None = None,
    pool: Any = None,
) -> list[dict[str, Any]]:
    """Simulate one chunk and return its result rows (a Dask task, or a call in process)."""
    from agrosim.engines.batch import simulate_batch
    from agrosim.engines.mujoco_batch import simulate_mujoco_batch
    from agrosim.model import load_parameters

    scenarios = [s for _, s, _ in indexed_cases]
    payload = [mp for _, _, mp in indexed_cases]
    if engine == "mujoco":
        r = simulate_mujoco_batch(scenarios, payload, model, nthread=nthread, pool=pool)
    else:
        r = simulate_batch(scenarios, load_parameters(model), payload)
    arm = load_parameters(model)
    rows = []
    for i, (index, s, mp) in enumerate(indexed_cases):
        k, c = s.drive_parameters(arm)
        row = {
            "case": index,
            "engine": engine,
            "vmax_mps": s.vmax_mps,
            "amax_mps2": s.amax_mps2,
            "stiffness_nm_per_rad": float(k[0]),
            "damping_nms_per_rad": float(c[0]),
            "damping": s.damping,
            "payload_kg": mp,
            "compensation": s.compensation,
        }
        row |= {f"start_{a}_m": x for a, x in zip("xyz", s.start_m, strict=True)}
        row |= {f"end_{a}_m": x for a, x in zip("xyz", s.end_m, strict=True)}
        row |= {
            "profile": s.profile,
            "branch": s.branch,
            "initial": s.initial,
            "tail_s": s.tail_s,
            "duration_s": float(r.duration_s[i]),
        }
        for label, arr in (
            ("max_abs_error", r.max_abs_error_motion_m),
            ("max_abs_error_all", r.max_abs_error_all_m),
            ("final_error", r.final_error_m),
        ):
            row |= {f"{label}_{a}_m": float(x) for a, x in zip("xyz", arr[i], strict=True)}
        row["max_norm_error_m"] = float(r.max_norm_error_motion_m[i])
        rows.append(row)
    return rows


def chunks(
    cases: list[tuple[Scenario, float]], size: int
) -> Iterator[list[tuple[int, Scenario, float]]]:
    """Chunks of (index, scenario, payload), cases of similar duration together."""
    order = sorted(range(len(cases)), key=lambda i: cases[i][0].end_time_s)
    for lo in range(0, len(order), size):
        yield [(i, *cases[i]) for i in order[lo : lo + size]]


def run_sweep(
    grid: SweepGrid,
    chunk_size: int | None = None,
    model: str | None = None,
    scheduler: str | None = None,
    nthread: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every case of ``grid``; rows in grid order. ``progress(n)`` is told of finished cases.

    Without ``scheduler`` the chunks run in this process (one rollout thread or numba thread per
    core); with it, each chunk is a task on the Dask cluster at that address.
    """
    from agrosim.model import load_parameters

    cases = grid.cases()
    arm = load_parameters(model)
    _check_paths(arm, cases)
    size = chunk_size or DEFAULT_CHUNK[grid.engine]
    parts = list(chunks(cases, size))
    rows: list[dict[str, Any]] = []
    if scheduler is None:
        from mujoco import rollout

        from agrosim.engines.mujoco_batch import default_threads

        # One persistent thread pool for every chunk (starting threads per chunk costs time).
        with rollout.Rollout(nthread=nthread or default_threads()) as pool:
            for part in parts:
                rows += run_chunk(grid.engine, part, model, nthread, pool)
                if progress:
                    progress(len(part))
    else:
        rows = _run_dask(grid.engine, parts, model, scheduler, progress)
    return sorted(rows, key=lambda r: r["case"])


def _run_dask(
    engine: str,
    parts: list[list[tuple[int, Scenario, float]]],
    model: str | None,
    scheduler: str,
    progress: Callable[[int], None] | None,
) -> list[dict[str, Any]]:
    from dask.distributed import Client, as_completed

    from agrosim.errors import AgrosimError

    try:
        client = Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise AgrosimError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}") from None
    try:
        # One thread per task on the workers: Dask already runs a task per worker thread.
        futures = client.map(
            run_chunk,
            [engine] * len(parts),
            parts,
            [model] * len(parts),
            [1] * len(parts),
            pure=False,
        )
        rows: list[dict[str, Any]] = []
        for future in as_completed(futures):
            part_rows = future.result()
            rows += part_rows
            if progress:
                progress(len(part_rows))
        return rows
    finally:
        client.close()


def _check_paths(arm: Any, cases: list[tuple[Scenario, float]]) -> None:
    """Check every case's path before any case runs.

    A path shared by many cases is checked once: :func:`agrosim.checks.check_path` caches.
    """
    for s, _ in cases:
        s.check(arm)


def write_results(path: Path, rows: list[dict[str, Any]]) -> None:
    """Write the rows as CSV with :data:`COLUMNS`."""
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})


def plot_sweep(
    rows: list[dict[str, Any]], grid: SweepGrid, out: Path, heatmap: tuple[str, str] | None = None
) -> list[str]:
    """``errors_vs_speed.png`` and, over two swept parameters, ``heatmap.png``; returns names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    others = [n for n in grid.swept if n != "vmax_mps"]
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(_value(r, n) for n in others), []).append(r)
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8), layout="constrained", sharex=True)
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
    plt.close(fig)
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
        fig, ax = plt.subplots(figsize=(6.5, 5), layout="constrained")
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
        for (i, j), val in np.ndenumerate(z):
            ax.text(j, i, f"{val:.1f}", ha="center", va="center", color="w", fontsize=8)
        ax.set_xticks(range(len(xs)), [str(x) for x in xs], rotation=45)
        ax.set_yticks(range(len(ys)), [str(y) for y in ys])
        ax.set_xlabel(a)
        ax.set_ylabel(b)
        fig.colorbar(im, label="max over axes of max |Δp| over the motion [mm]")
        fig.savefig(out / "heatmap.png", dpi=110)
        plt.close(fig)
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

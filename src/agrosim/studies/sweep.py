"""Parameter sweeps: a grid of cases, run in chunks on any engine's batch, here or on Dask.

A :class:`SweepGrid` is the Cartesian product of the values given for each parameter. Cases are
sorted by duration and cut into chunks (each chunk one ``simulate_batch`` call, so padding is
small); chunks run in this process or as tasks on a Dask cluster. Only one row of maxima per case
is kept.

Before any case runs, the grid is checked (types and shapes of its values, every case's values,
every path) and its cost estimated: the rows and cases it keeps, and each chunk's buffers at the
step each case will take (:mod:`agrosim.scenario.budget`). A case that goes unstable is, unless
``strict``, reported in its row (``status``, maxima NaN) and the sweep goes on.
"""

from __future__ import annotations

import contextlib
import itertools
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import MISSING, dataclass, fields
from pathlib import Path
from typing import Any

from agrosim import choices
from agrosim.choices import COMPENSATION, DAMPER, ENGINE, SHAPER
from agrosim.engines.base import REPORT_KEYS
from agrosim.errors import DriveError, LimitError, ScenarioError, SimulationError, WorkspaceError
from agrosim.physics.two_inertia import TwoInertiaDrive
from agrosim.scenario import TABLE1_END_M, TABLE1_START_M, Scenario, read_toml
from agrosim.scenario.budget import Limits, check_memory, current, limits

DEFAULT_CHUNK = {"mujoco": 32, "analytic": 8, "analytic-rk4": 64}
"""Cases per chunk: enough to fill every core, small enough to keep a chunk's buffers ~100 MB."""

Point = tuple[float, float, float]
VALUE_FIELDS = (
    "vmax_mps",
    "amax_mps2",
    "stiffness_nm_per_rad",
    "damping_nms_per_rad",
    "damper",
    "payload_kg",
    "compensation",
    "shaper",
)
"""The grid's fields that take a list of scalar values (``start_m``, ``end_m`` take points)."""
POINT_FIELDS = ("start_m", "end_m")
"""The grid's fields that take a list of points (x, y, z) [m]."""
TEXT_FIELDS = ("damper", "compensation", "shaper")
"""The listed fields whose values are names (the other listed ones are numbers)."""
OPTIONAL_FIELDS = ("stiffness_nm_per_rad", "damping_nms_per_rad")
"""Listed fields whose values may be ``None`` (the model file's value)."""
CASE_BYTES = 12_000
"""Memory one case of a grid keeps for the whole sweep [bytes]: its scenario and its result
row (measured ~7 kB, tests/test_budget.py)."""


def _is_number(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _check_values(name: str, values: object) -> tuple[Any, ...]:
    """A listed field's values as a tuple, each of the right type (one-line error naming it)."""
    if isinstance(values, (str, bytes)) or not isinstance(values, (list, tuple)):
        values = (values,)
    out: list[Any] = []
    for v in values:
        if name in POINT_FIELDS:
            if not isinstance(v, (list, tuple)) or len(v) != 3 or not all(_is_number(x) for x in v):
                raise ScenarioError(f"{name} = {v!r}: each point must be 3 numbers x, y, z [m]")
            out.append(tuple(float(x) for x in v))
        elif name in TEXT_FIELDS:
            if not isinstance(v, str):
                raise ScenarioError(f"{name} = {v!r} must be a name (a string)")
            out.append(v)
        elif v is None and name in OPTIONAL_FIELDS:
            out.append(None)
        elif not _is_number(v):
            raise ScenarioError(f"{name} = {v!r} must be a number or a list of numbers")
        else:
            out.append(float(v))
    return tuple(out)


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
    damper: tuple[str, ...] = (DAMPER.default,)
    """Damper readings."""
    payload_kg: tuple[float, ...] = (0.0,)
    """Point masses at P [kg]."""
    start_m: tuple[Point, ...] = (TABLE1_START_M,)
    """Start points of P [m]."""
    end_m: tuple[Point, ...] = (TABLE1_END_M,)
    """End points of P [m]."""
    compensation: tuple[str, ...] = (COMPENSATION.default,)
    """Drive command shaping (:mod:`agrosim.control.compensation`); the shorthand
    ``shaped[:KIND]`` and ``COMP+shaped[:KIND]`` name a shaper too."""
    shaper: tuple[str, ...] = (SHAPER.default,)
    """Input shapers of the path's time law (:mod:`agrosim.control.shaping`), crossed with the
    compensations (a compensation's shorthand that names a shaper takes ``none`` here)."""
    shaper_pose: str = choices.SHAPER_POSE.default
    """The pose whose modes every case's shaper is designed for."""
    controller_mass_scale: float = 1.0
    """The controller's link masses and inertias relative to the true ones [1]."""
    controller_stiffness_scale: float = 1.0
    """The controller's drive stiffness relative to the true one [1]."""
    profile: str = choices.PROFILE.default
    """Speed profile of every case."""
    branch: str = choices.BRANCH.default
    """IK branch of every case."""
    initial: str = choices.INITIAL.default
    """Initial state of every case."""
    tail_s: float = choices.TAIL_S
    """Settling time after the motion [s]."""
    engine: str = ENGINE.default
    """The engine that runs the cases (:func:`agrosim.engines.names`)."""
    drive: TwoInertiaDrive | None = None
    """The drive of every case: ``None`` the paper's, or a two-inertia drive (``--drive``)."""
    jmax_mps3: float | None = None
    """Jerk limit of the S-curve profiles [m/s³] (``None``: a_max / JERK_TIME_S)."""

    def __post_init__(self) -> None:
        for name in (*VALUE_FIELDS, *POINT_FIELDS):
            values = getattr(self, name)
            if values is None and name == "amax_mps2":
                continue
            values = _check_values(name, values)
            if len(values) == 0:
                raise ScenarioError(f"{name} needs at least one value")
            object.__setattr__(self, name, values)
        if (self.amax_mps2 is None) == (self.amax_ratio is None):
            raise ScenarioError(
                "give either amax values (amax_mps2, --amax) or a ratio (amax_ratio, "
                "--amax-ratio R: a_max = R·v_max)"
            )
        for name in ("amax_ratio", "tail_s", "controller_mass_scale", "controller_stiffness_scale"):
            v = getattr(self, name)
            if v is not None and not _is_number(v):
                raise ScenarioError(f"{name} = {v!r} must be a number")
        if self.amax_ratio is not None and not (
            math.isfinite(self.amax_ratio) and self.amax_ratio > 0
        ):
            raise ScenarioError(f"amax ratio = {self.amax_ratio!r} 1/s must be finite and > 0")
        for choice in (
            choices.PROFILE,
            choices.BRANCH,
            choices.INITIAL,
            choices.SHAPER_POSE,
            ENGINE,
        ):
            choice.check(getattr(self, choice.name))

    @property
    def size(self) -> int:
        """Number of cases (the product of the lengths), without building them."""
        n = 1
        for name in (*VALUE_FIELDS, *POINT_FIELDS):
            values = getattr(self, name)
            n *= len(values) if values is not None else 1
        return n

    def check_heatmap(self, pair: Sequence[str] | None) -> tuple[str, str] | None:
        """The heat map's two parameters, checked before anything runs.

        ``pair`` (two different swept parameters), or the first two swept ones, or ``None``
        if fewer than two are swept.

        Raises:
            ScenarioError: a name is not a swept parameter, or both are the same.
        """
        if pair is None:
            return (self.swept[0], self.swept[1]) if len(self.swept) >= 2 else None
        a, b = pair
        swept = ", ".join(self.swept) or "none"
        for name in (a, b):
            if name not in self.swept:
                raise ScenarioError(
                    f"heat-map parameter {name!r} is not swept (given more than one value); "
                    f"swept here: {swept}"
                )
        if a == b:
            raise ScenarioError(f"the heat map needs two different parameters, not {a!r} twice")
        return a, b

    def describe(self, s: Scenario) -> str:
        """A case by its swept values, for messages: ``v_max = 3.71 m/s, damper = relative``."""
        parts = []
        for name in self.swept or ["vmax_mps"]:
            value = getattr(s, name)
            if name in POINT_FIELDS:
                value = "(" + ", ".join(f"{x:g}" for x in value) + ")"
            elif isinstance(value, float):
                value = f"{value:g}"
            parts.append(f"{name} = {value}")
        return ", ".join(parts)

    @property
    def swept(self) -> list[str]:
        """Parameters with more than one value (the columns worth plotting against)."""
        names = [*VALUE_FIELDS, "start_m", "end_m"]
        return [n for n in names if getattr(self, n) is not None and len(getattr(self, n)) > 1]

    def cases(self) -> list[Scenario]:
        """Every case, in grid order; each scenario is validated."""
        amaxes: Sequence[float | None] = self.amax_mps2 if self.amax_mps2 is not None else (None,)
        out: list[Scenario] = []
        for v, a, k, c, d, mp, comp, sh, p0, p1 in itertools.product(
            self.vmax_mps,
            amaxes,
            self.stiffness_nm_per_rad,
            self.damping_nms_per_rad,
            self.damper,
            self.payload_kg,
            self.compensation,
            self.shaper,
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
                damper=d,  # type: ignore[arg-type]
                payload_kg=float(mp),
                tail_s=self.tail_s,
                branch=self.branch,  # type: ignore[arg-type]
                initial=self.initial,  # type: ignore[arg-type]
                profile=self.profile,  # type: ignore[arg-type]
                compensation=comp,  # type: ignore[arg-type]
                shaper=sh,  # type: ignore[arg-type]
                shaper_pose=self.shaper_pose,  # type: ignore[arg-type]
                controller_mass_scale=self.controller_mass_scale,
                controller_stiffness_scale=self.controller_stiffness_scale,
                drive=self.drive,
                jmax_mps3=self.jmax_mps3,
                name=f"case {len(out)}",
            )
            out.append(s)
        return out


GRID_KEYS = {f.name for f in fields(SweepGrid)}


def _required(f: Any) -> bool:
    """Whether the grid field ``f`` has no default (the file must give it)."""
    return f.default is MISSING and f.default_factory is MISSING


def load_grid(path: str | Path) -> SweepGrid:
    """Read a :class:`SweepGrid` from TOML; lists for swept values, scalars for fixed ones.

    A point (``start_m``, ``end_m``) is a list of three numbers, several points a list of such
    lists. ``drive`` names the drive as ``--drive`` does: ``paper``, a preset or a drive file (a
    relative path is looked up beside the grid file first).

    Raises:
        ScenarioError: the file cannot be read or its values have the wrong type or shape, one
            line naming the file and the key.
    """
    if str(path).strip() == "":
        raise ScenarioError("grid file '' is empty; give a TOML file")
    from agrosim.scenario.files import resolve_drive

    data = read_toml(path, "grid", GRID_KEYS)
    try:
        if "drive" in data:
            beside = Path(path).parent / str(data["drive"])
            data["drive"] = resolve_drive(beside if beside.is_file() else str(data["drive"]))
    except ScenarioError as exc:
        raise ScenarioError(f"grid file {str(path)!r}: {exc}") from None
    for key in POINT_FIELDS:
        v = data.get(key)
        if isinstance(v, list) and v and not isinstance(v[0], list):
            data[key] = [v]  # one point
    missing = [f.name for f in fields(SweepGrid) if f.name not in data and _required(f)]
    if missing:
        raise ScenarioError(
            f"grid file {str(path)!r}: {', '.join(missing)} is missing; give the swept values "
            "as a list (e.g. vmax_mps = [1.0, 2.0], max speeds of P [m/s])"
        )
    try:
        grid = SweepGrid(**data)
        check_grid_size(grid)  # before building the cases: a huge grid is refused at once
        grid.cases()  # every case's values checked now, with the file's name
        return grid
    except LimitError:
        raise
    except (ScenarioError, WorkspaceError) as exc:
        raise ScenarioError(f"grid file {str(path)!r}: {exc}") from None


COLUMNS = (
    ["case", "engine", *VALUE_FIELDS]
    + [f"start_{a}_m" for a in "xyz"]
    + [f"end_{a}_m" for a in "xyz"]
    + ["profile", "branch", "initial", "shaper_pose", "tail_s", "duration_s"]
    + [f"max_abs_error_{a}_m" for a in "xyz"]
    + [f"max_abs_error_all_{a}_m" for a in "xyz"]
    + [f"final_error_{a}_m" for a in "xyz"]
    + ["max_norm_error_m", "status"]
)
"""Columns of ``results.csv``: every parameter, then the maxima over the motion and over the
motion and tail, the error at the end, the largest distance ‖Δp‖ over the motion, and the
case's status (``ok``, ``warning: …`` or ``failed: …``, whose maxima are NaN)."""
DRIVE_COLUMNS = [f"{key}_{j}" for key in REPORT_KEYS for j in (1, 2, 3)]
"""With a two-inertia drive, the drive report per joint: peak |τ_m| [N·m], fraction of the motion
the clip is active, peak motor speed [rad/s] (``peak_motor_torque_nm_1``, …)."""
OK = "ok"


def _engine_options(
    engine: str, nthread: int | None, timestep_s: float | None = None
) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if nthread is not None and engine != "analytic":
        out["nthread"] = nthread
    if timestep_s is not None and engine != "analytic":
        out["timestep_s"] = timestep_s
    return out


def run_chunk(
    engine: str,
    indexed_cases: list[tuple[int, Scenario]],
    model: str | Path | None = None,
    nthread: int | None = None,
    runner: Any = None,
    strict: bool = True,
    limits_in_force: Limits | None = None,
) -> list[dict[str, Any]]:
    """Simulate one chunk and return its result rows (a Dask task, or a call in process).

    ``runner`` is an open engine to reuse (its thread pool); else one is made for this chunk.
    If the batch fails (a case went unstable), its cases are run one by one: with ``strict``
    the first failing case raises, naming its values; else each failure is its row's status.
    ``limits_in_force`` are the client's limits, for a task that runs in another process.
    """
    with limits(
        limits_in_force.memory_bytes if limits_in_force else None,
        limits_in_force.adaptive_steps if limits_in_force else None,
    ):
        return _run_chunk(engine, indexed_cases, model, nthread, runner, strict)


def _run_chunk(
    engine: str,
    indexed_cases: list[tuple[int, Scenario]],
    model: str | Path | None,
    nthread: int | None,
    runner: Any,
    strict: bool,
) -> list[dict[str, Any]]:
    from agrosim.engines import get
    from agrosim.engines.base import BatchResult
    from agrosim.model import load_parameters
    from agrosim.plan import build_plan

    nominal = load_parameters(model)

    status = [OK] * len(indexed_cases)
    plans: list[Any] = []
    for i, (index, s) in enumerate(indexed_cases):
        try:
            plans.append(build_plan(s, model))
        except (SimulationError, DriveError) as exc:  # e.g. the drives cannot hold the arm
            if strict:
                raise SimulationError(f"case {index} ({_describe(s)}): {exc} (--strict)") from None
            status[i] = f"failed: {exc}"
            plans.append(None)
    runnable = [i for i, p in enumerate(plans) if p is not None]
    with contextlib.ExitStack() as stack:
        if runner is None:
            runner = stack.enter_context(get(engine, **_engine_options(engine, nthread)))  # type: ignore[arg-type]
        parts: list[tuple[list[int], Any]] = []
        try:
            if runnable:
                parts = [(runnable, runner.simulate_batch([plans[i] for i in runnable]))]
        except SimulationError:  # find the cases that failed, one by one
            parts = []
            for i in runnable:
                try:
                    parts.append(([i], runner.simulate_batch([plans[i]])))
                except SimulationError as exc:
                    if strict:
                        raise SimulationError(
                            f"case {indexed_cases[i][0]} ({_describe(plans[i].scenario)}): "
                            f"{exc} (--strict)"
                        ) from None
                    status[i] = f"failed: {exc}"
        r = _with_failures(BatchResult, parts, len(plans))
    for i, plan in enumerate(plans):
        warnings = plan.modes.warnings(choices.SAMPLE_PERIOD_S) if status[i] == OK else []
        if warnings and strict:  # as simulate --strict: numbers the model cannot vouch for
            raise SimulationError(
                f"case {indexed_cases[i][0]} ({_describe(plan.scenario)}): {warnings[0]} (--strict)"
            )
        if warnings:
            status[i] = "warning: " + "; ".join(warnings)
    rows = []
    for i, (index, s) in enumerate(indexed_cases):
        plan = plans[i]
        k, c = s.drive_parameters(nominal)
        row = {
            "case": index,
            "engine": engine,
            "vmax_mps": s.vmax_mps,
            "amax_mps2": s.amax_mps2,
            "stiffness_nm_per_rad": float(k[0]),
            "damping_nms_per_rad": float(c[0]),
            "damper": s.damper,
            "payload_kg": s.payload_kg,
            "compensation": s.compensation,
            "shaper": s.shaper,
        }
        row |= {f"start_{a}_m": x for a, x in zip("xyz", s.start_m, strict=True)}
        row |= {f"end_{a}_m": x for a, x in zip("xyz", s.end_m, strict=True)}
        row |= {
            "profile": s.profile,
            "branch": s.branch,
            "initial": s.initial,
            "shaper_pose": s.shaper_pose,
            "tail_s": s.tail_s,
            "duration_s": plan.duration_s if plan is not None else s.duration_s,
        }
        for label, arr in (
            ("max_abs_error", r.max_abs_error_motion_m),
            ("max_abs_error_all", r.max_abs_error_all_m),
            ("final_error", r.final_error_m),
        ):
            row |= {f"{label}_{a}_m": float(x) for a, x in zip("xyz", arr[i], strict=True)}
        row["max_norm_error_m"] = float(r.max_norm_error_motion_m[i])
        for key in REPORT_KEYS:
            values = getattr(r, key)
            if values is not None:
                row |= {f"{key}_{j + 1}": float(values[i, j]) for j in range(3)}
        row["status"] = status[i]
        rows.append(row)
    return rows


def _describe(s: Scenario) -> str:
    return (
        f"v_max {s.vmax_mps:g} m/s, a_max {s.amax_mps2:g} m/s², damper {s.damper}"
        + (f", k {s.stiffness_nm_per_rad:g} N·m/rad" if s.stiffness_nm_per_rad else "")
        + (f", c {s.damping_nms_per_rad:g} N·m·s/rad" if s.damping_nms_per_rad is not None else "")
        + (f", payload {s.payload_kg:g} kg" if s.payload_kg else "")
        + (f", compensation {s.compensation}" if s.compensation != "none" else "")
    )


def _with_failures(batch: Any, parts: list[tuple[list[int], Any]], n: int) -> Any:
    """The parts merged; the cases in no part get NaN maxima."""
    import numpy as np

    nan = batch(
        np.full(1, np.nan),
        np.full((1, 3), np.nan),
        np.full((1, 3), np.nan),
        np.full((1, 3), np.nan),
        np.full(1, np.nan),
    )
    done = {i for idx, _ in parts for i in idx}
    parts = parts + [([i], nan) for i in range(n) if i not in done]
    return batch.merge(parts, n)


def chunks(cases: list[Scenario], size: int) -> Iterator[list[tuple[int, Scenario]]]:
    """Chunks of (index, scenario), cases of similar duration together."""
    order = sorted(range(len(cases)), key=lambda i: cases[i].end_time_s)
    for lo in range(0, len(order), size):
        yield [(i, cases[i]) for i in order[lo : lo + size]]


def check_chunk_size(size: object) -> int:
    """``size`` checked to be a whole number ≥ 1 (one-line error)."""
    if isinstance(size, bool) or not isinstance(size, int) or size < 1:
        raise ScenarioError(f"chunk size = {size!r} is not allowed; use a whole number ≥ 1")
    return size


def check_grid_size(grid: SweepGrid) -> int:
    """The number of cases, refused (before building them) if their rows would not fit."""
    n = grid.size
    check_memory(n * CASE_BYTES, f"a sweep of {n:,} cases (their scenarios and result rows)")
    return n


def check_budget(
    grid: SweepGrid, parts: list[list[tuple[int, Scenario]]], model: str | Path | None
) -> None:
    """Refuse, before any case runs, a chunk or a case above a limit.

    A chunk whose buffers would exceed the memory limit, or a case the adaptive engine would
    need too many steps for.
    """
    from agrosim.engines import get
    from agrosim.engines.base import EngineBase
    from agrosim.scenario.budget import check_steps

    engine: EngineBase = get(grid.engine)  # type: ignore[assignment]
    for whole in parts:
        part, plans = [], []
        for i, s in whole:
            try:
                o = _outline(s, model)
                o.modes  # noqa: B018 -- its equilibria, where a case that cannot rest fails
            except (SimulationError, DriveError):
                continue  # a case that cannot run: its row will say why
            plans.append(o)
            part.append((i, s))
        if grid.engine == "analytic":
            for (i, s), plan in zip(part, plans, strict=True):
                check_steps(
                    engine.predicted_steps(plan),  # type: ignore[attr-defined]
                    f"case {i} ({grid.describe(s)}) on the adaptive analytic engine",
                )
                check_memory(engine.memory_bytes(plan), f"case {i} ({grid.describe(s)})")  # type: ignore[attr-defined]
            continue
        groups: dict[float, list[Any]] = {}
        for plan in plans:
            groups.setdefault(engine.step_for(plan).timestep_s, []).append(plan)  # type: ignore[attr-defined]
        for dt, group in groups.items():
            need, nstep, _ = engine.memory_bytes(group, dt, False)  # type: ignore[attr-defined]
            check_memory(
                need,
                f"a chunk of {len(group)} case{'s' if len(group) != 1 else ''} on {grid.engine} "
                f"({nstep:,} steps of {dt:.4g} s each)",
            )


def _outline(s: Scenario, model: str | Path | None) -> Any:
    """What the budget needs of a case's plan, without building its command."""
    from agrosim.plan import outline

    return outline(s, model)


Parts = list[list[tuple[int, Scenario]]]


def prepare_sweep(
    grid: SweepGrid, chunk_size: int | None = None, model: str | Path | None = None
) -> Parts:
    """Every check of a sweep, before any case runs; its chunks of (index, scenario).

    Raises:
        ScenarioError: a case's values or the chunk size are not allowed.
        WorkspaceError: a case's path cannot be followed.
        LimitError: the sweep or one of its chunks would exceed a limit.
    """
    from agrosim.model import load_parameters

    size = check_chunk_size(chunk_size) if chunk_size is not None else DEFAULT_CHUNK[grid.engine]
    check_grid_size(grid)
    cases = grid.cases()
    arm = load_parameters(model)
    for s in cases:  # every path before any case runs (a path shared by many is checked once)
        s.check(arm)
    parts = list(chunks(cases, size))
    check_budget(grid, parts, model)
    return parts


def run_sweep(
    grid: SweepGrid,
    chunk_size: int | None = None,
    model: str | Path | None = None,
    scheduler: str | None = None,
    nthread: int | None = None,
    progress: Callable[[int], None] | None = None,
    strict: bool = True,
    parts: Parts | None = None,
    timestep_s: float | None = None,
) -> list[dict[str, Any]]:
    """Run every case of ``grid``; rows in grid order. ``progress(n)`` is told of finished cases.

    Without ``scheduler`` the chunks run in this process (one rollout thread or numba thread per
    core); with it, each chunk is a task on the Dask cluster at that address. Every case and its
    cost is checked before the first one runs. With ``strict`` (the default here; the command
    line's ``--strict``) a case that goes unstable stops the sweep; else it is reported in its
    row and the sweep goes on.

    ``parts`` are those :func:`prepare_sweep` returned, if it was called already. ``timestep_s``
    gives the engine's step (MuJoCo and the batched engine; in process only), checked like any.

    Raises:
        ScenarioError: a case's values or the chunk size are not allowed.
        WorkspaceError: a case's path cannot be followed.
        LimitError: the sweep or one of its chunks would exceed a limit.
    """
    from agrosim.engines import get

    if timestep_s is not None and scheduler is not None:
        raise ScenarioError("a sweep's own step is for runs in this process, not on Dask")
    if parts is None:
        parts = prepare_sweep(grid, chunk_size, model)
    rows: list[dict[str, Any]] = []
    if scheduler is None:
        # One engine, and so one persistent thread pool, for every chunk.
        options = _engine_options(grid.engine, nthread, timestep_s)
        with get(grid.engine, **options) as runner:  # type: ignore[attr-defined]
            for part in parts:
                rows += run_chunk(grid.engine, part, model, nthread, runner, strict)
                if progress:
                    progress(len(part))
    else:
        rows = _run_dask(grid.engine, parts, model, scheduler, progress, strict)
    return sorted(rows, key=lambda r: r["case"])


def check_scheduler(address: str) -> str:
    """A Dask scheduler address checked without importing Dask: ``[scheme://]host:port``.

    Raises:
        ScenarioError: empty, an unknown scheme, no host, or a port that is not 1–65535.
    """
    text = address.strip()
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = choices.SCHEDULER_SCHEME.default, text
    usage = "give [scheme://]host:port, e.g. tcp://127.0.0.1:8786"
    if scheme not in choices.SCHEDULER_SCHEME.values:
        raise ScenarioError(
            f"scheduler address {address!r} has an unknown scheme {scheme!r}; use one of "
            f"{', '.join(choices.SCHEDULER_SCHEME.values)} ({usage})"
        )
    if rest.startswith("["):  # [IPv6]:port
        host, bracket, port = rest[1:].partition("]")
        port = port[1:] if bracket and port.startswith(":") else ("" if bracket else None)  # type: ignore[assignment]
    else:
        host, _, port = rest.rpartition(":")
    if not host or port is None or "/" in host:
        raise ScenarioError(f"scheduler address {address!r} has no host; {usage}")
    if not (port.isdigit() and 1 <= int(port) <= 65535):
        raise ScenarioError(
            f"scheduler address {address!r} has no valid port (1 to 65535); {usage}"
        )
    return f"{scheme}://{rest}"


def _run_dask(
    engine: str,
    parts: list[list[tuple[int, Scenario]]],
    model: str | Path | None,
    scheduler: str,
    progress: Callable[[int], None] | None,
    strict: bool,
) -> list[dict[str, Any]]:
    from dask.distributed import Client, as_completed

    from agrosim.errors import AgrosimError

    address = check_scheduler(scheduler)
    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as exc:
        reason = " ".join(str(exc).split())
        raise AgrosimError(f"cannot reach the Dask scheduler at {address!r}: {reason}") from None
    futures: list[Any] = []
    try:
        # One thread per task on the workers: Dask already runs a task per worker thread.
        n = len(parts)
        futures = client.map(
            run_chunk,
            [engine] * n,
            parts,
            [model] * n,
            [1] * n,
            [None] * n,
            [strict] * n,
            [current()] * n,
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
        if futures:  # an error or an interrupt: stop what the cluster still runs for us
            client.cancel([f for f in futures if not f.done()])
        client.close()

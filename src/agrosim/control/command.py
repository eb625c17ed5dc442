"""The drive command of one scenario: what each drive is told, at any time, in every form.

Built once per plan (:func:`build_command`). Its *channels* are, for the paper's drive,
θ_cmd and θ̇_cmd (6 columns) and, for a two-inertia drive, θ_cmd, θ̇_cmd and the feedforward
torque τ_ff (9 columns; :mod:`agrosim.control.motor`). It evaluates exactly and vectorised at any
array of times (:meth:`DriveCommand.values`), and gives each engine the form it integrates:

* adaptive engines: :meth:`~DriveCommand.interpolant`, Chebyshev polynomials on cells inside one
  smooth piece (the command is analytic there, so the error is at rounding level, and unlike a
  spline it has no kinks an adaptive solver would have to resolve);
* the batched RK4 engine: :meth:`~DriveCommand.step_table`, the command's one-sided values at the
  start, middle and end of every step of a grid into which the profile's breakpoints are inserted
  as nodes — no step straddles a point where the command jumps or kinks;
* MuJoCo: :meth:`~DriveCommand.held` (one value per step: its midpoint, start or exact mean) and
  :meth:`~DriveCommand.history` (node values for MuJoCo's interpolated control history).

Without compensation the command depends only on the path, the IK branch and the geometry, so
the tables are cached on those (in a cache bounded in bytes, :data:`CACHE_BYTES`): sweeps over
drive values build them once. Long arrays of times are evaluated block by block
(:data:`SAMPLE_BLOCK`), and what building a command allocates is estimated before it is built
(:func:`command_bytes`, :mod:`agrosim.scenario.budget`).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from agrosim.control.chebyshev import PiecewiseChebyshev
from agrosim.control.compensation import (
    TORQUE_NODE_S,
    PiecewiseTorque,
    RelativeFilter,
    relative_filter,
    torque_along,
)
from agrosim.control.motor import (
    CELL_S,
    DEGREE,
    FORCING_NODE_S,
    ONE_SIDED_S,
    MotorLaw,
    inversion,
)
from agrosim.model import ArmParameters
from agrosim.physics.drives import Drive
from agrosim.physics.two_inertia import TwoInertiaDrive
from agrosim.scenario import Scenario
from agrosim.scenario.path import Reference, clear_ik_memo
from agrosim.scenario.segments import ReferenceMotion

Array = NDArray[np.float64]

CHEBYSHEV_CELL_S = 5e-3
"""Longest cell of :meth:`DriveCommand.interpolant` [s]."""
CHEBYSHEV_DEGREE = 11
"""Polynomial degree per cell (Chebyshev points of the first kind, all strictly inside a cell,
so a command that steps at a breakpoint is sampled from the piece's own side)."""
JUMP_TOLERANCE = 1e-9
"""A one-sided difference at a breakpoint below this [rad, rad/s, N·m] (relative to the
channel's scale) is no jump: the command is continuous there."""

FLOAT_BYTES = 8
"""Size of one float64 [bytes]."""
SAMPLE_BYTES = 480
"""Peak memory of evaluating the command at one time [bytes]: the IK of the path and its
temporaries (measured 409 B per time with ``tracemalloc``, tests/test_budget.py)."""
JET_BYTES = 900
"""Peak memory of the two-inertia feedforward's exact inversion at one time [bytes]: the IK and
inverse-dynamics jets and their temporaries, the cells' coefficients (measured 630 B per time
with ``tracemalloc``, tests/test_budget.py)."""
TORQUE_NODE_BYTES = 600
"""Memory per node of a compensation's Pinocchio torque splines and of the relative damper's
exact filter over them [bytes] (measured 453 B, tests/test_budget.py)."""
COMMAND_BASE_BYTES = 150_000
"""Memory a compensated command needs whatever its length [bytes]: the controller's Pinocchio
data, the splines' and the filter's fixed parts (measured up to 80 kB)."""
CACHE_BYTES = 256 * 1024**2
"""Most memory the cache of reference tables keeps [bytes]."""
SAMPLE_BLOCK = 65536
"""Times evaluated at once: longer arrays are sampled block by block, so that evaluating the
command needs at most SAMPLE_BLOCK × :data:`SAMPLE_BYTES` beyond its result."""


def sampling_bytes(n: int) -> float:
    """Peak memory of sampling the command at ``n`` times, besides the result [bytes]."""
    return min(n, SAMPLE_BLOCK) * SAMPLE_BYTES


def interpolant_bytes(duration_s: float, channels: int) -> float:
    """Peak memory of :meth:`DriveCommand.interpolant` over a piece of ``duration_s`` [bytes].

    Its Chebyshev points (:data:`CHEBYSHEV_DEGREE` + 1 per cell of at most
    :data:`CHEBYSHEV_CELL_S`), the command sampled there and the cells' coefficients and their
    conversion (about five rows of the channels per point).
    """
    points = (math.ceil(duration_s / CHEBYSHEV_CELL_S) + 1) * (CHEBYSHEV_DEGREE + 1)
    return sampling_bytes(points) + points * 5 * channels * FLOAT_BYTES


def table_bytes(channels: int) -> float:
    """Memory a step table keeps per step [bytes]: 3 rows of the channels, times, step, lengths.

    See :class:`StepTable`; building it needs about twice that more, per step, besides
    :func:`sampling_bytes`.
    """
    return FLOAT_BYTES * (3 * channels + 4)


def held_bytes(channels: int, scheme: str) -> float:
    """Memory of MuJoCo's controls per step while they are built [bytes] (held or history).

    The result (one row of the channels) and, for the exact ``mean``, the 6 Gauss points' values.
    """
    return FLOAT_BYTES * channels * (7 if scheme == "mean" else 2)


def _in_blocks(f: Callable[[Array], Array], t: Array) -> Array:
    """``f`` (values (n, m)) evaluated on ``t`` block by block, filled into one result."""
    flat = t.reshape(-1)
    first = f(flat[:SAMPLE_BLOCK])
    out = np.empty((flat.size, first.shape[-1]))
    out[:SAMPLE_BLOCK] = first
    for lo in range(SAMPLE_BLOCK, flat.size, SAMPLE_BLOCK):
        out[lo : lo + SAMPLE_BLOCK] = f(flat[lo : lo + SAMPLE_BLOCK])
    return out.reshape((*t.shape, out.shape[-1]))


def command_bytes(scenario: Scenario, duration_s: float | None = None) -> float:
    """Memory that building the drive command of ``scenario`` allocates [bytes] (an estimate).

    ``duration_s`` is the motion's time [s] when the plan follows a motion of its own (a pick
    cycle's), else the scenario's path's.

    Nothing for the IK reference itself (it is evaluated when sampled, see
    :data:`SAMPLE_BYTES`); for a compensation of the paper's drive, its torque nodes along the
    motion (and the relative damper's filter over them); for a two-inertia drive's feedforward,
    the exact inversion at its forcing nodes and at the Chebyshev points of its cells.
    """
    if scenario.compensation == "none":
        return 0.0
    motion_s = scenario.duration_s if duration_s is None else duration_s
    if scenario.drive is None:
        return (motion_s / TORQUE_NODE_S + 4) * TORQUE_NODE_BYTES + COMMAND_BASE_BYTES
    if scenario.compensation == "static":
        return 0.0  # G(q_r) where sampled
    forcing = motion_s / FORCING_NODE_S + 2
    cells = (motion_s / CELL_S + 1) * (DEGREE + 1)
    return (forcing + cells) * JET_BYTES + COMMAND_BASE_BYTES


class _PaperLaw:
    """θ_cmd, θ̇_cmd of the paper's drive for each compensation (:mod:`.compensation`)."""

    channels = 6
    link_feedback_gain = 0.0

    def __init__(
        self, reference: ReferenceMotion, scenario: Scenario, arm: ArmParameters, model_file: str
    ) -> None:
        self.reference, self.scenario, self.arm = reference, scenario, arm
        self._static: PiecewiseTorque | None = None
        self._torque: PiecewiseTorque | None = None
        self._filter: RelativeFilter | None = None
        mode = scenario.compensation
        if mode == "none":
            return
        k, c = scenario.drive_parameters(arm)
        self._k_c, self._c = k * scenario.controller_stiffness_scale, c
        scale = float(scenario.controller_mass_scale)
        if mode == "static":
            self._static = torque_along(reference, arm, model_file, scale, "gravity")
        elif scenario.damper == "absolute":
            self._torque = torque_along(reference, arm, model_file, scale, "rnea")
        else:
            self._filter = relative_filter(
                reference, arm, model_file, scale, _triple(self._k_c), _triple(c)
            )

    def values(self, t: Array) -> Array:
        s = self.scenario
        _, q_r, qd_r, qdd_r = self.reference.at(self.arm, t)
        if s.compensation == "none":
            return np.concatenate([q_r, qd_r], axis=-1)
        if self._static is not None:
            G, G_dot = self._static(t)
            return np.concatenate([q_r + G / self._k_c, qd_r + G_dot / self._k_c], axis=-1)
        if self._torque is not None:
            tau, tau_dot = self._torque(t)
            q_ff = q_r + (tau + self._c * qd_r) / self._k_c
            qd_ff = qd_r + (tau_dot + self._c * qdd_r) / self._k_c
        else:
            assert self._filter is not None
            e, ed = self._filter(t)
            q_ff, qd_ff = q_r + e, qd_r + ed
        if s.compensation == "feedforward":
            return np.concatenate([q_ff, qd_ff], axis=-1)
        g = s.feedback_gain  # the equivalent drive's command (compensation.effective_drive)
        return np.concatenate([(q_ff + g * q_r) / (1 + g), (qd_ff + g * qd_r) / (1 + g)], axis=-1)


def _triple(a: Array) -> tuple[float, float, float]:
    return (float(a[0]), float(a[1]), float(a[2]))


@dataclass(frozen=True)
class StepTable:
    """The command on a step grid with the breakpoints inserted, for the batched RK4 engine."""

    times: Array
    """Node times (N + 1,) [s]: the uniform steps' nodes and the breakpoints, sorted."""
    values: Array
    """(N, 3, channels): each interval's one-sided value at its start, its middle, its end."""
    step: NDArray[np.int64]
    """(N,): the uniform step index an interval ends on, or −1 (it ends at a breakpoint)."""
    starts: Array
    """(N,): each interval's start time [s]."""
    lengths: Array
    """(N,): each interval's length [s]."""

    @staticmethod
    def empty(intervals: int, channels: int) -> StepTable:
        """A table of ``intervals`` rows to fill (:meth:`DriveCommand.step_table`'s ``into``).

        It keeps no node ``times`` (an empty array): its rows are all a kernel reads.
        """
        return StepTable(
            np.empty(0),
            np.empty((intervals, 3, channels)),
            np.empty(intervals, dtype=np.int64),
            np.empty(intervals),
            np.empty(intervals),
        )

    def rows(self, lo: int, hi: int) -> StepTable:
        """Rows ``lo`` to ``hi`` of an :meth:`empty` table, as a table of views."""
        return StepTable(
            self.times,
            self.values[lo:hi],
            self.step[lo:hi],
            self.starts[lo:hi],
            self.lengths[lo:hi],
        )


class DriveCommand:
    """The command of one scenario's drives, for the nominal arm (what the controller knows)."""

    def __init__(
        self,
        reference: ReferenceMotion,
        scenario: Scenario,
        arm: ArmParameters,
        model_file: str,
        drive: Drive,
    ) -> None:
        """Build the command (module doc).

        Args:
            reference: The commanded motion (the scenario's own, or a reshaped one).
            scenario: Gives the compensation, the drive values and the model errors.
            arm: The nominal arm.
            model_file: The arm's MJCF file (for the controller's Pinocchio model).
            drive: The drive the plant has (a two-inertia drive's command needs it).
        """
        self.reference = reference
        self.scenario = scenario
        self.arm = arm
        self.law: _PaperLaw | MotorLaw = (
            MotorLaw(reference, scenario, arm, drive)
            if isinstance(drive, TwoInertiaDrive)
            else _PaperLaw(reference, scenario, arm, model_file)
        )
        self._cache: dict[object, object] = {}

    @property
    def channels(self) -> int:
        """Columns of :meth:`values`: 6 (paper's drive) or 9 (two-inertia)."""
        return self.law.channels

    @property
    def link_feedback_gain(self) -> float:
        """γ of the link-side feedback the engines close around a two-inertia drive's motor."""
        return self.law.link_feedback_gain

    @property
    def breakpoints_s(self) -> tuple[float, ...]:
        """Times in (0, T] where the command is not smooth (the profile's phase changes) [s]."""
        return self.reference.breakpoints_s

    @property
    def _geometry_only(self) -> bool:
        # Without compensation a line's command is its IK alone: cached across plans.
        return self.scenario.compensation == "none" and isinstance(self.reference, Reference)

    def values(self, t: Array) -> Array:
        """Every channel at times ``t`` (any shape), ``t.shape + (channels,)``.

        More than :data:`SAMPLE_BLOCK` times are evaluated block by block.
        """
        t = np.asarray(t, dtype=float)
        if t.size > SAMPLE_BLOCK:  # in blocks, so that the IK's temporaries stay small
            return _in_blocks(self.law.values, t)
        return self.law.values(t)

    def sample(self, t: Array) -> tuple[Array, Array]:
        """θ_cmd [rad] and θ̇_cmd [rad/s] at times ``t`` [s], each ``t.shape + (3,)``.

        For the paper drive's ``feedback`` it is the equivalent drive's command
        (:func:`agrosim.control.compensation.effective_drive`); for a two-inertia drive's, the
        feedforward plus γ q_r.
        """
        v = self.values(t)
        return v[..., 0:3], v[..., 3:6]

    def values_at_rest(self) -> Array:
        """Every channel just before the motion starts (t = 0⁻, the arm at rest), (channels,)."""
        return self.values(np.array([-1e-9]))[0]

    def at_rest(self) -> Array:
        """θ_cmd just before the motion starts [rad]."""
        return self.values_at_rest()[:3]

    def jumps(self) -> Array:
        """Every channel's jump at each breakpoint, (n_breakpoints, channels).

        Each side's limit is extrapolated linearly from two samples inside its piece
        (2 v(b ± ε) − v(b ± 2ε), error O(ε²)), so that a channel's slope is not taken for a jump.
        """
        if "jumps" not in self._cache:
            b, e = np.array(self.breakpoints_s), ONE_SIDED_S
            right = 2 * self.values(b + e) - self.values(b + 2 * e)
            left = 2 * self.values(b - e) - self.values(b - 2 * e)
            self._cache["jumps"] = right - left
        return self._cache["jumps"]  # type: ignore[return-value]

    @property
    def continuous(self) -> bool:
        """Whether no channel jumps anywhere (kinks are allowed)."""
        d = self.jumps()
        if d.size == 0:
            return True
        scale = np.maximum(1.0, np.abs(self.values(np.array(self.breakpoints_s))).max(axis=0))
        return bool(np.all(np.abs(d) <= JUMP_TOLERANCE * scale))

    # --- adaptive engines --------------------------------------------------------------------

    def interpolant(self, lo: float, hi: float) -> Callable[[float], Array]:
        """The command on one smooth piece [lo, hi] as a fast callable f(t) → (channels,).

        Chebyshev polynomials of degree :data:`CHEBYSHEV_DEGREE` on cells of at most
        :data:`CHEBYSHEV_CELL_S` (:class:`~agrosim.control.chebyshev.PiecewiseChebyshev`): the
        command is analytic inside a piece, so the error is at rounding level (tests: < 1e-11 of
        each channel's scale). Clamped outside [lo, hi].
        """
        return PiecewiseChebyshev(self.values, (lo, hi), CHEBYSHEV_CELL_S, CHEBYSHEV_DEGREE).scalar

    def piece_polynomial(self, lo: float, hi: float) -> tuple[Array, Array]:
        """:meth:`interpolant`'s cells as a piecewise polynomial, for compiled integrators.

        Returns:
            (breaks (cells + 1,) [s], coefficients (degree + 1, cells, channels)) in
            ``scipy.interpolate.PPoly``'s layout (:meth:`PiecewiseChebyshev.ppoly
            <agrosim.control.chebyshev.PiecewiseChebyshev.ppoly>`).
        """
        return PiecewiseChebyshev(self.values, (lo, hi), CHEBYSHEV_CELL_S, CHEBYSHEV_DEGREE).ppoly()

    # --- the batched RK4 engine --------------------------------------------------------------

    def step_table(self, timestep_s: float, nstep: int, into: StepTable | None = None) -> StepTable:
        """The command on ``nstep`` steps of ``timestep_s`` with every breakpoint a node.

        Each interval [t_i, t_i+1] carries the command's values at t_i⁺, at its middle and at
        t_i+1⁻ — the stage values of one RK4 step, one-sided where the command jumps.

        ``into`` (rows of a :meth:`StepTable.empty` table, :meth:`step_intervals` of them): the
        table is written there and not kept, so that a batch's tables are built where its
        kernel reads them, without a copy; else it is built once and kept.
        """
        h, n = float(timestep_s), int(nstep)
        if into is None:
            return self._tabulated("table", h, n, 0)  # type: ignore[return-value]
        if self._geometry_only:  # shared across plans: copied from the cache
            cached = self._tabulated("table", h, n, 0)
            assert isinstance(cached, StepTable)
            for name in ("values", "step", "starts", "lengths"):
                getattr(into, name)[...] = getattr(cached, name)
            return into
        return _build_table(self.values, self.breakpoints_s, h, n, into)

    def step_intervals(self, timestep_s: float, nstep: int) -> int:
        """Rows of :meth:`step_table`: the ``nstep`` steps and the breakpoints inside them."""
        return _table_times(self.breakpoints_s, float(timestep_s), int(nstep))[0].size - 1

    # --- MuJoCo ------------------------------------------------------------------------------

    def held(self, timestep_s: float, nstep: int, how: str) -> Array:
        """One value per step to hold over it, (nstep, channels), read-only.

        ``midpoint``: the command at the step's middle (second order; a held start lags half a
        step); ``start``: at its start; ``mean``: its exact mean over the step (6-point
        Gauss–Legendre on each smooth part, split at the breakpoints), so that the impulse of a
        command that jumps inside a step is right too.
        """
        return self._tabulated(how, float(timestep_s), int(nstep), 0)  # type: ignore[return-value]

    def history(self, timestep_s: float, nstep: int, delay_steps: int) -> tuple[Array, Array]:
        """Node values for a control history read ``delay_steps`` steps late, read-only.

        Returns:
            (controls (nstep, channels): the command at (n + d)·h for steps n = 0 … nstep − 1,
            buffer (4, channels): at (j + d)·h for j = −4 … −1, the history at t = 0).
        """
        a = self._tabulated("history", float(timestep_s), int(nstep), int(delay_steps))
        return a[4:], a[:4]  # type: ignore[index]

    def _tabulated(self, kind: str, h: float, nstep: int, delay: int) -> object:
        if self._geometry_only:
            assert isinstance(self.reference, Reference)
            return _reference_tabulated(
                self.reference, self.arm.geometry(), self.channels, kind, h, nstep, delay
            )
        key = (kind, h, nstep, delay)
        if key not in self._cache:
            self._cache[key] = _tabulate(self.values, self.breakpoints_s, kind, h, nstep, delay)
        return self._cache[key]


def _tabulate(
    values: Callable[[Array], Array],
    breakpoints: tuple[float, ...],
    kind: str,
    h: float,
    nstep: int,
    delay: int,
) -> object:
    if kind == "table":
        return _build_table(values, breakpoints, h, nstep)
    if kind == "start":
        out = values(h * np.arange(nstep, dtype=float))
    elif kind == "midpoint":
        out = values(h * (np.arange(nstep, dtype=float) + 0.5))
    elif kind == "mean":
        out = _step_means(values, breakpoints, h, nstep)
    else:
        out = values(h * (np.arange(-4, nstep, dtype=float) + delay))
    out.flags.writeable = False
    return out


_TABLES: OrderedDict[tuple[object, ...], object] = OrderedDict()
"""Reference tables by (reference, geometry, channels, kind, step, steps, delay), oldest first."""


def _nbytes(value: object) -> int:
    if isinstance(value, StepTable):
        names = ("times", "values", "step", "starts", "lengths")
        return sum(getattr(value, f).nbytes for f in names)
    if isinstance(value, tuple):
        return sum(_nbytes(v) for v in value)
    return int(getattr(value, "nbytes", 0))


def _reference_tabulated(
    reference: Reference,
    geometry: ArmParameters,
    channels: int,
    kind: str,
    h: float,
    nstep: int,
    delay: int,
) -> object:
    """A line's IK command in one of its forms, from a cache that keeps at most CACHE_BYTES."""
    key = (reference, geometry, channels, kind, h, nstep, delay)
    if key in _TABLES:
        _TABLES.move_to_end(key)
        return _TABLES[key]

    def values(t: Array) -> Array:
        def block(x: Array) -> Array:
            _, q, qd, _ = reference.at(geometry, x)
            extra = [np.zeros_like(q)] * ((channels - 6) // 3)
            return np.concatenate([q, qd, *extra], axis=-1)

        t = np.asarray(t, dtype=float)
        return _in_blocks(block, t) if t.size > SAMPLE_BLOCK else block(t)

    value = _tabulate(values, reference.breakpoints_s, kind, h, nstep, delay)
    _TABLES[key] = value
    kept = sum(_nbytes(v) for v in _TABLES.values())
    while kept > CACHE_BYTES and len(_TABLES) > 1:  # the newest entry always stays
        _, old = _TABLES.popitem(last=False)
        kept -= _nbytes(old)
    return value


@functools.lru_cache(maxsize=8)
def _table_times(
    breakpoints: tuple[float, ...], h: float, nstep: int
) -> tuple[Array, NDArray[np.bool_]]:
    """(node times (N + 1,) [s], whether each is a breakpoint off the grid), read-only."""
    grid = h * np.arange(nstep + 1)
    end = grid[-1]
    inside = np.array([b for b in breakpoints if 0 < b < end and not _on_grid(b, h)])
    times = np.sort(np.concatenate([grid, inside]))
    is_bp = np.isin(times, inside)
    times.flags.writeable = is_bp.flags.writeable = False
    return times, is_bp


def _build_table(
    values: Callable[[Array], Array],
    breakpoints: tuple[float, ...],
    h: float,
    nstep: int,
    into: StepTable | None = None,
) -> StepTable:
    times, is_bp = _table_times(breakpoints, h, nstep)
    end = times[-1]
    n = times.size - 1
    node_vals = values(times)
    table = into.values if into is not None else np.empty((n, 3, node_vals.shape[-1]))
    table[:, 0] = node_vals[:-1]
    table[:, 1] = values(0.5 * (times[1:] + times[:-1]))
    table[:, 2] = node_vals[1:]
    # One-sided values at breakpoints (also at grid nodes that are breakpoints).
    bp_all = np.array([b for b in breakpoints if 0 < b < end])
    if bp_all.size:
        at = np.flatnonzero(np.isin(np.round(times / h, 9), np.round(bp_all / h, 9)) | is_bp)
        at = at[(at > 0) & (at < times.size - 1)]
        table[at, 0] = values(times[at] + ONE_SIDED_S)
        table[at - 1, 2] = values(times[at] - ONE_SIDED_S)
    if into is not None:
        into.step[...] = np.where(is_bp[1:], -1, np.round(times[1:] / h).astype(np.int64))
        into.starts[...] = times[:-1]
        into.lengths[...] = np.diff(times)
        return into
    step = np.where(is_bp[1:], -1, np.round(times[1:] / h).astype(np.int64))
    starts, lengths = times[:-1].copy(), np.diff(times)
    for a in (table, step, starts, lengths):
        a.flags.writeable = False
    return StepTable(times, table, step, starts, lengths)


def _on_grid(b: float, h: float) -> bool:
    return abs(b / h - round(b / h)) < 1e-9


def _step_means(
    values: Callable[[Array], Array], breakpoints: tuple[float, ...], h: float, nstep: int
) -> Array:
    """Exact means over each step: Gauss–Legendre on the parts between breakpoints."""
    x, w = np.polynomial.legendre.leggauss(6)
    starts = h * np.arange(nstep)
    mean = (0.5 * w[None, :, None] * values(starts[:, None] + 0.5 * h * (1 + x))).sum(axis=1)
    inside: dict[int, list[float]] = {}
    for b in breakpoints:
        n = math.floor(b / h)
        if 0 <= n < nstep and b - n * h > 1e-12 * max(1.0, b):  # on a node nothing straddles
            inside.setdefault(n, []).append(b)
    for n, bs in inside.items():
        edges = [n * h, *sorted(bs), (n + 1) * h]
        acc = np.zeros(mean.shape[1])
        for lo, hi in itertools.pairwise(edges):
            t = 0.5 * (lo + hi) + 0.5 * (hi - lo) * x  # Gauss points: never on an edge
            acc = acc + (0.5 * (hi - lo) * w[:, None] * values(t)).sum(axis=0)
        mean[n] = acc / h
    return mean


def clear_cache() -> None:
    """Forget every cached part of commands (benchmarks and the memory tests build them cold).

    The reference tables, the memoised IK, the compensations' torques and filters and the
    two-inertia inversions.
    """
    _TABLES.clear()
    clear_ik_memo()
    torque_along.cache_clear()
    relative_filter.cache_clear()
    inversion.cache_clear()


def cached_bytes() -> int:
    """Memory the cache of reference tables keeps now [bytes]."""
    return sum(_nbytes(v) for v in _TABLES.values())


def build_command(
    scenario: Scenario,
    arm: ArmParameters,
    model_file: str,
    drive: Drive,
    reference: ReferenceMotion | None = None,
) -> DriveCommand:
    """The drive command of ``scenario`` for ``drive``, along ``reference`` (default: its own)."""
    return DriveCommand(reference or scenario.motion, scenario, arm, model_file, drive)

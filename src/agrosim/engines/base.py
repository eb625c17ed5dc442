"""What every engine is and returns: the :class:`Engine` protocol and the two result types.

An engine integrates plans (:mod:`agrosim.plan`). ``simulate`` runs one case and returns its
time series (:class:`SimulationResult`); ``simulate_batch`` runs many and returns only their
error maxima (:class:`BatchResult`), so that a sweep's memory grows with the batch, not with time.
Both accept scenarios too, planned on the shipped model.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar, Protocol, TypeVar, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from agrosim.plan import Plan
from agrosim.scenario import Scenario

Array = NDArray[np.float64]
T = TypeVar("T")
Case = Scenario | Plan
"""What an engine takes: a scenario (planned on the shipped model) or a plan."""


@dataclass(frozen=True)
class DriveSeries:
    """What a two-inertia drive did during a run: its motors' time series and limits."""

    theta: Array
    """Motor angles, link side (n, 3) [rad]."""
    theta_dot: Array
    """Motor speeds, link side (n, 3) [rad/s]."""
    tau_unclipped: Array
    """Motor torque before the clip, u (n, 3) [N·m]."""
    tau_m: Array
    """Motor torque clip(u, ±τ_max) (n, 3) [N·m]."""
    torque_limit_nm: Array
    """τ_max (3,) [N·m]."""
    speed_limit_rad_per_s: Array
    """Motor speed limit (3,) [rad/s]."""
    saturated_time_s: Array
    """Time the clip is active within 0 ≤ t ≤ T (3,) [s]: exact from located switches
    (adaptive and batched engines) or counted per step (MuJoCo)."""

    def report(self, t: Array, duration_s: float) -> dict[str, Any]:
        """The per-joint drive report over the motion 0 ≤ t ≤ T (lists of three).

        Peaks are taken on the output samples; the saturated fraction is
        ``saturated_time_s / T``. The speed limit is checked, not enforced by the model.
        """
        sel = t <= duration_s + 1e-12
        speed = np.max(np.abs(self.theta_dot[sel]), axis=0)
        return {
            "peak_motor_torque_nm": np.max(np.abs(self.tau_m[sel]), axis=0).tolist(),
            "saturated_fraction": (self.saturated_time_s / duration_s).tolist(),
            "peak_motor_speed_radps": speed.tolist(),
            "speed_limit_exceeded": (speed > self.speed_limit_rad_per_s).tolist(),
            "torque_limit_nm": self.torque_limit_nm.tolist(),
            "speed_limit_rad_per_s": self.speed_limit_rad_per_s.tolist(),
        }


@dataclass(frozen=True)
class SimulationResult:
    """Time series of one run, sampled on a common grid.

    Arrays have ``n`` rows, one per sample time; the last axis of the (n, 3) arrays is x, y, z
    for positions and θ1, θ2, θ3 for angles.
    """

    engine: str
    """The engine's registry name."""
    scenario: Scenario
    """What was simulated."""
    duration_s: float
    """Motion time T [s] of the plan that was simulated (the end of the commanded motion)."""
    t: Array
    """Sample times (n,) [s], from 0 to T + tail."""
    p_cmd: Array
    """Commanded P (n, 3) [m]."""
    p: Array
    """Realised P (n, 3) [m]."""
    q_cmd: Array
    """Commanded (drive) angles (n, 3) [rad]."""
    q: Array
    """Realised link angles (n, 3) [rad]."""
    settings: dict[str, Any] = field(default_factory=dict)
    """Engine settings (integrator, step, tolerances) and the plant's drive parameters."""
    drive: DriveSeries | None = None
    """A two-inertia drive's motors (``None`` for the paper's drive)."""

    def drive_report(self) -> dict[str, Any] | None:
        """The per-joint drive report over 0 ≤ t ≤ T (:meth:`DriveSeries.report`), or ``None``."""
        return None if self.drive is None else self.drive.report(self.t, self.duration_s)

    @property
    def error(self) -> Array:
        """Positioning error Δp = p_realised − p_commanded, (n, 3) [m].

        (The paper defines the error as commanded minus realised; the sign is the only difference.)
        """
        return self.p - self.p_cmd

    def max_abs_error_m(self, until_s: float | None = None) -> Array:
        """Max |Δp| per axis (3,) [m] over samples with t ≤ ``until_s`` (default: all)."""
        sel = slice(None) if until_s is None else self.t <= until_s + 1e-12
        return np.max(np.abs(self.error[sel]), axis=0)

    def max_norm_error_m(self, until_s: float | None = None) -> float:
        """Max ‖Δp‖ [m] over samples with t ≤ ``until_s`` (default: all)."""
        sel = slice(None) if until_s is None else self.t <= until_s + 1e-12
        return float(np.max(np.linalg.norm(self.error[sel], axis=-1)))

    def summary(self) -> dict[str, Any]:
        """The figures written to ``summary.json``."""
        d = self.scenario.to_dict()
        d["stiffness_nm_per_rad"] = self.settings.get("stiffness_nm_per_rad")
        d["damping_nms_per_rad"] = self.settings.get("damping_nms_per_rad")
        out = {
            "engine": self.engine,
            "scenario": d,
            "settings": self.settings,
            "duration_s": self.duration_s,
            "max_abs_error_motion_m": self.max_abs_error_m(self.duration_s).tolist(),
            "max_abs_error_all_m": self.max_abs_error_m().tolist(),
            "max_norm_error_motion_m": self.max_norm_error_m(self.duration_s),
            "final_error_m": self.error[-1].tolist(),
            "samples": int(self.t.size),
        }
        report = self.drive_report()
        if report is not None:
            out["drive"] = report
        return out


@dataclass(frozen=True)
class BatchResult:
    """Error maxima of each case of a batch; arrays have one row per case."""

    duration_s: Array
    """Motion time T per case (B,) [s]."""
    max_abs_error_motion_m: Array
    """max |Δp| per axis over 0 ≤ t ≤ T, (B, 3) [m]."""
    max_abs_error_all_m: Array
    """max |Δp| per axis over 0 ≤ t ≤ T + tail, (B, 3) [m]."""
    final_error_m: Array
    """Δp at t = T + tail, (B, 3) [m]."""
    max_norm_error_motion_m: Array
    """max ‖Δp‖ (the distance from the commanded point) over 0 ≤ t ≤ T, (B,) [m]."""
    peak_motor_torque_nm: Array | None = None
    """Two-inertia drives: max |τ_m| over 0 ≤ t ≤ T per joint, (B, 3) [N·m] (NaN for a case
    with the paper's drive); ``None`` when no case has one."""
    saturated_fraction: Array | None = None
    """Two-inertia drives: fraction of 0 ≤ t ≤ T with the clip active, (B, 3) [1]."""
    peak_motor_speed_radps: Array | None = None
    """Two-inertia drives: max |θ̇| over 0 ≤ t ≤ T per joint, (B, 3) [rad/s]."""

    @classmethod
    def from_results(cls, results: Sequence[SimulationResult]) -> BatchResult:
        """The maxima of full time series (for engines that integrate one case at a time)."""
        reports = [r.drive_report() for r in results]
        drive: dict[str, Array | None] = dict.fromkeys(REPORT_KEYS)
        if any(rep is not None for rep in reports):
            for key in REPORT_KEYS:
                drive[key] = np.array(
                    [np.full(3, np.nan) if rep is None else rep[key] for rep in reports]
                )
        return cls(
            np.array([r.duration_s for r in results]),
            np.array([r.max_abs_error_m(r.duration_s) for r in results]),
            np.array([r.max_abs_error_m() for r in results]),
            np.array([r.error[-1] for r in results]),
            np.array([r.max_norm_error_m(r.duration_s) for r in results]),
            **drive,
        )

    @classmethod
    def merge(cls, parts: Sequence[tuple[Sequence[int], BatchResult]], n: int) -> BatchResult:
        """One result of ``n`` cases in case order from parts, each with the case indices it holds.

        A drive field no part has stays ``None``; rows of a part without it are NaN.
        """
        if len(parts) == 1 and list(parts[0][0]) == list(range(n)):
            return parts[0][1]
        out: dict[str, Array | None] = {}
        for f in fields(cls):
            arrays = [(idx, getattr(r, f.name)) for idx, r in parts]
            if all(a is None for _, a in arrays):
                out[f.name] = None
                continue
            like = next(a for _, a in arrays if a is not None)
            full = np.full((n, *like.shape[1:]), np.nan)
            for idx, a in arrays:
                if a is not None:
                    full[np.asarray(idx, dtype=int)] = a
            out[f.name] = full
        return cls(**out)  # type: ignore[arg-type]


REPORT_KEYS = ("peak_motor_torque_nm", "saturated_fraction", "peak_motor_speed_radps")
"""The drive report's per-joint figures that a batch keeps (and ``summary.json``'s ``drive``)."""


@runtime_checkable
class Engine(Protocol):
    """A simulation engine: one case with its time series, or many with their maxima."""

    name: ClassVar[str]
    """Its registry name (:func:`agrosim.engines.names`)."""

    def simulate(self, case: Case) -> SimulationResult:
        """Simulate one case and return its sampled time series."""
        ...

    def simulate_batch(self, cases: Sequence[Case]) -> BatchResult:
        """Simulate every case and return their error maxima, in order."""
        ...

    def describe(self) -> str:
        """One line naming the method and its settings, for output headers."""
        ...


class EngineBase:
    """Shared behaviour: a context manager (for engines that hold thread pools) and plans."""

    name: ClassVar[str] = ""

    def __enter__(self) -> EngineBase:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Release what the engine holds (thread pools); it stays usable."""

    def check(self, case: Case) -> Any:
        """Refuse, before anything is allocated, a run of ``case`` this engine cannot vouch for.

        Engines check their step against the plan's fastest mode and the run's memory and steps
        against the limits (:mod:`agrosim.scenario.budget`); ``simulate`` does the same. Returns
        the step taken, for fixed-step engines, else ``None``.

        Raises:
            LimitError: the step, the memory or the steps are beyond what is allowed.
        """
        return None


_done: threading.Event | None = None
"""Set when the last :func:`run_interruptible` worker has finished (it may outlive an
interrupt). An event rather than ``Thread.join``/``is_alive``: a ``join`` interrupted by a signal
handler's exception can mark a running thread as stopped (CPython's bpo-45274 guard)."""
WAIT_S = 0.05
"""How often a waiting thread wakes to let signal handlers run [s]."""


def run_interruptible(fn: Callable[[], T]) -> T:
    """Run ``fn``, a long call into compiled code, in a worker thread and wait for its result.

    Python runs signal handlers only in the main thread and only between bytecodes, so a long
    ``mujoco.rollout`` or numba kernel called directly would hold off Ctrl-C (and the command
    line's SIGTERM handler) until it returns. Both release the GIL, so here the caller waits in
    short waits during which handlers run: an interrupt propagates at once, the worker (which
    only fills arrays its caller allocated) finishes on its own, and the command line exits the
    process. A call that starts while an interrupted worker still runs waits for it first: the
    kernels must not run twice at once.
    """
    global _done
    while _done is not None and not _done.wait(WAIT_S):
        pass
    box: dict[str, Any] = {}
    done = threading.Event()

    def target() -> None:
        try:
            box["value"] = fn()
        except BaseException as exc:  # handed to the waiting thread
            box["error"] = exc
        finally:
            done.set()

    _done = done
    threading.Thread(target=target, name="agrosim-engine", daemon=True).start()
    while not done.wait(WAIT_S):
        pass
    if "error" in box:
        raise box["error"]
    return box["value"]


def worker_running() -> bool:
    """Whether an engine's worker thread is still running (after an interrupt)."""
    return _done is not None and not _done.is_set()

"""Batched analytic engine: the verified equations of motion, fixed-step RK4, many cases at once.

Every case is integrated by classic RK4 in a compiled kernel — :mod:`agrosim.engines.kernel` for
the paper's drive, :mod:`agrosim.engines.kernel_two_inertia` (switch-aware) for two-inertia
drives — cases in parallel over the cores. The step grid is the uniform one with the profile's
breakpoints inserted as nodes (:meth:`~agrosim.control.command.DriveCommand.step_table`), and the
command is exact and one-sided at every stage, so no step straddles a point where the command
jumps or kinks: the scheme keeps its fourth order there, as it does at the torque clip's located
switches. Cases may differ in path, speed, drive values and payload; each case stops counting at
its own end time T + tail. A batch keeps only the maxima, never every time series, so memory
grows with the batch size, not with the number of batches; a single case keeps its time series.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba.typed import List
from numpy.typing import NDArray

from agrosim import choices
from agrosim.choices import Equations
from agrosim.engines import kernel, kernel_two_inertia
from agrosim.engines.base import BatchResult, Case, DriveSeries, EngineBase, SimulationResult
from agrosim.engines.sampling import sample_times, steps_per_sample
from agrosim.errors import ScenarioError, SimulationError
from agrosim.model import ArmParameters
from agrosim.physics.kinematics import forward
from agrosim.physics.two_inertia import TwoInertiaDrive, motor_torque
from agrosim.plan import Plan, as_plan

Array = NDArray[np.float64]


@dataclass
class Rk4Engine(EngineBase):
    """The analytic model, fixed-step RK4 compiled with numba, cases in parallel."""

    name: ClassVar[str] = "analytic-rk4"
    equations: Equations = choices.DEFAULT_EQUATIONS
    """``derived`` (verified) or ``printed`` eqs (1)–(3)."""
    timestep_s: float = choices.RK4_TIMESTEP_S
    """RK4 step [s]. Halving it changes the Table 1 maxima by 9e-8 relative (measured); the
    engine agrees with MuJoCo to < 1e-5 relative (tests/test_batch.py)."""
    sample_period_s: float = choices.SAMPLE_PERIOD_S
    """Spacing of the samples the maxima are taken over [s] — the same grid as the other
    engines', so that their maxima are comparable."""

    def __post_init__(self) -> None:
        choices.EQUATIONS.check(self.equations)
        steps_per_sample(self.sample_period_s, self.timestep_s)

    def describe(self) -> str:  # noqa: D102
        return f"RK4 (numba), step {self.timestep_s * 1e3:g} ms, {self.equations} equations"

    def simulate(self, case: Case) -> SimulationResult:
        """Simulate one case; returns its time series."""
        plan = as_plan(case)
        run = self._run([plan], record=True)
        t = run.t_samples
        values = plan.command.values(t)
        settings = {
            "method": "RK4",
            "timestep_s": self.timestep_s,
            "equations": self.equations,
            "sample_period_s": self.sample_period_s,
            **plan.drive_settings(),
        }
        y = run.samples[0]
        q = y[:, 0:3]
        series = None
        drive = plan.two_inertia
        if drive is not None:
            settings["switches"] = int(run.switches[0])
            u = run.u_samples[0]
            series = DriveSeries(
                y[:, 3:6],
                y[:, 9:12],
                u,
                motor_torque(drive, u),
                drive.tau_max,
                drive.speed_max,
                run.saturated[0],
            )
        return SimulationResult(
            self.name,
            plan.scenario,
            plan.duration_s,
            t,
            plan.p_cmd(t),
            forward(plan.arm, q),
            values[:, 0:3],
            q,
            settings,
            series,
        )

    def simulate_batch(self, cases: Sequence[Case]) -> BatchResult:
        """Simulate every case at once (one kernel call per drive model); returns the maxima."""
        plans = [as_plan(c) for c in cases]
        groups: dict[bool, list[int]] = {}
        for i, p in enumerate(plans):
            groups.setdefault(p.two_inertia is not None, []).append(i)
        parts = []
        for idx in groups.values():
            group = [plans[i] for i in idx]
            run = self._run(group, record=False)
            T = np.array([p.duration_s for p in group])
            drive = (
                (run.peak_torque, run.saturated / T[:, None], run.peak_speed)
                if group[0].two_inertia is not None
                else (None, None, None)
            )
            parts.append((idx, BatchResult(T, run.motion, run.total, run.final, run.norm, *drive)))
        return BatchResult.merge(parts, len(plans))

    def _run(self, plans: list[Plan], record: bool) -> _Run:
        B = len(plans)
        two = plans[0].two_inertia is not None
        if self.equations == "printed" and (two or any(p.scenario.payload_kg for p in plans)):
            raise ScenarioError(
                "the printed equations (1)-(3) assume the paper's links and drive; use the "
                "derived equations with a payload or a two-inertia drive"
            )
        dt = self.timestep_s
        stride = steps_per_sample(self.sample_period_s, dt)
        ends = np.array([p.end_time_s for p in plans])
        t_samples = sample_times(float(ends.max()), self.sample_period_s)
        tables = []
        for plan in plans:
            # Each case's command up to its own end only (the kernel stops there): in a batch of
            # mixed durations the short cases do not pay for the longest one.
            own = min(t_samples.size - 1, math.floor(plan.end_time_s / self.sample_period_s + 1e-9))
            tables.append(plan.command.step_table(dt, own * stride))
        # Every case's own table, passed as it is (no padding, no copy: mixed durations cost
        # nothing and a sweep's tables stay in the plans' caches).
        starts, lengths, table, node_step = List(), List(), List(), List()
        for tab in tables:
            starts.append(tab.starts)
            lengths.append(tab.lengths)
            table.append(tab.values)
            node_step.append(tab.step)
        p_cmd = np.stack([plan.p_cmd(t_samples) for plan in plans])
        motion, total, final = np.zeros((B, 3)), np.zeros((B, 3)), np.zeros((B, 3))
        norm = np.zeros(B)
        diverged = np.empty(B)
        ns = t_samples.size
        if not two:
            params = np.array(
                [
                    case_parameters(p.arm, p.stiffness_nm_per_rad, p.damping_nms_per_rad, p)
                    for p in plans
                ]
            )
            q0 = np.array([p.q0 for p in plans])
            q_samples = np.zeros((B, ns, 3)) if record else np.zeros((1, 1, 3))
            kernel.integrate(
                params, q0, lengths, table, node_step, p_cmd, self.sample_period_s, stride,
                self.equations == "printed", motion, total, final, norm, diverged, record,
                q_samples,
            )  # fmt: skip
            samples = np.concatenate([q_samples, np.zeros_like(q_samples)], axis=-1)
            empty = np.zeros((B, 3))
            self._raise(plans, diverged, dt)
            return _Run(t_samples, motion, total, final, norm, samples, empty, empty, empty,
                        empty, np.zeros(B, dtype=np.int64))  # fmt: skip
        params = np.array([two_inertia_parameters(p) for p in plans])
        y0 = np.array([p.state0 for p in plans])
        peak_torque, saturated, peak_speed = np.zeros((B, 3)), np.zeros((B, 3)), np.zeros((B, 3))
        switches = np.zeros(B, dtype=np.int64)
        y_samples = np.zeros((B, ns, 12)) if record else np.zeros((1, 1, 12))
        u_samples = np.zeros((B, ns, 3)) if record else np.zeros((1, 1, 3))
        kernel_two_inertia.integrate(
            params, y0, starts, lengths, table, node_step, p_cmd, self.sample_period_s,
            stride, choices.RK4_SUBSTEPS_MAX, motion, total, final, norm, diverged, peak_torque,
            saturated, peak_speed, switches, record, y_samples, u_samples,
        )  # fmt: skip
        self._raise(plans, diverged, dt)
        return _Run(t_samples, motion, total, final, norm, y_samples, u_samples, peak_torque,
                    saturated, peak_speed, switches)  # fmt: skip

    @staticmethod
    def _raise(plans: list[Plan], diverged: Array, dt: float) -> None:
        bad = np.flatnonzero(diverged != -1.0)
        if not bad.size:
            return
        i = int(bad[0])
        name = plans[i].scenario.name
        if diverged[i] == kernel_two_inertia.CHATTER:
            raise SimulationError(
                f"case {i} ({name}): the torque clip switched more than "
                f"{choices.RK4_SUBSTEPS_MAX} times in one step (it chatters)"
            )
        raise SimulationError(
            f"case {i} ({name}) diverged at t = {diverged[i]:.6g} s: the RK4 step {dt:g} s is "
            "too large for its drives' stiffness and damping"
        )


@dataclass(frozen=True)
class _Run:
    t_samples: Array
    motion: Array
    total: Array
    final: Array
    norm: Array
    samples: Array
    u_samples: Array
    peak_torque: Array
    saturated: Array
    peak_speed: Array
    switches: NDArray[np.int64]


def case_parameters(arm: ArmParameters, k: Array, c: Array, plan: Plan) -> Array:
    """One row of the paper kernel's parameter table (layout in :mod:`agrosim.engines.kernel`)."""
    row = np.empty(kernel.N_PARAMS)
    row[kernel.J_Y1], row[kernel.J_X2], row[kernel.J_Y2] = arm.J_Y1, arm.J_X2, arm.J_Y2
    row[kernel.J_Z2], row[kernel.J_X3], row[kernel.J_Y3] = arm.J_Z2, arm.J_X3, arm.J_Y3
    row[kernel.J_Z3], row[kernel.M2], row[kernel.M3] = arm.J_Z3, arm.m2, arm.m3
    row[kernel.R2], row[kernel.R3], row[kernel.L2] = arm.r2, arm.r3, arm.l2
    row[kernel.L3], row[kernel.LAM], row[kernel.G] = arm.l3, arm.lambda1, arm.g
    row[kernel.K1 : kernel.K3 + 1] = k
    row[kernel.C1 : kernel.C3 + 1] = c
    row[kernel.RELATIVE] = 1.0 if plan.scenario.damper == "relative" else 0.0
    row[kernel.T_MOTION], row[kernel.T_END] = plan.duration_s, plan.end_time_s
    return row


def two_inertia_parameters(plan: Plan) -> Array:
    """One row of the two-inertia kernel's table (:mod:`agrosim.engines.kernel_two_inertia`)."""
    drive = plan.two_inertia
    assert isinstance(drive, TwoInertiaDrive)
    kt = kernel_two_inertia
    row = np.empty(kt.N_PARAMS)
    row[: kt.ARM_PARAMS] = case_parameters(plan.arm, drive.k, drive.c_t, plan)[: kt.ARM_PARAMS]
    for start, values in (
        (kt.B1, drive.B),
        (kt.K1, drive.k),
        (kt.CT1, drive.c_t),
        (kt.CB1, drive.c_b),
        (kt.KP1, drive.kp),
        (kt.KD1, drive.kd),
        (kt.TMAX1, drive.tau_max),
    ):
        row[start : start + 3] = values
    row[kt.GAMMA] = plan.command.link_feedback_gain
    row[kt.T_MOTION], row[kt.T_END] = plan.duration_s, plan.end_time_s
    return row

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

The step is chosen or checked against each plan's fastest mode (:mod:`agrosim.engines.stepping`,
:data:`agrosim.choices.RK4_MAX_STEP_RATE`; for a two-inertia drive the motors' modes are among
them) and the run's memory checked before anything is allocated (:mod:`agrosim.scenario.budget`).
The kernel runs on ``nthread`` numba threads.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np
from numpy.typing import NDArray

from agrosim import choices
from agrosim.choices import Equations
from agrosim.control.command import StepTable, sampling_bytes, table_bytes
from agrosim.engines import kernel, kernel_two_inertia
from agrosim.engines.base import (
    BatchResult,
    Case,
    DriveSeries,
    EngineBase,
    SimulationResult,
    run_interruptible,
)
from agrosim.engines.sampling import sample_times, steps_per_sample
from agrosim.engines.stepping import Step, choose_step
from agrosim.errors import ScenarioError, SimulationError
from agrosim.model import ArmParameters
from agrosim.physics.kinematics import forward
from agrosim.physics.two_inertia import STATE_SIZE, TwoInertiaDrive, motor_torque
from agrosim.plan import Outline, Plan, as_outline, as_plan
from agrosim.scenario.budget import FLOAT_BYTES, check_memory, check_threads, format_count
from agrosim.scenario.budget import current as current_limits

Array = NDArray[np.float64]
SAMPLE_OUT_BYTES = 800
"""Memory per output sample of one case's time series [bytes] (as for MuJoCo)."""
DRIVE_SAMPLE_BYTES = 1200
"""More memory per output sample of a two-inertia case's time series [bytes]: its 12 states
and 3 torques kept by the kernel, the command's 9 channels and the drive report's series."""


@dataclass
class Rk4Engine(EngineBase):
    """The analytic model, fixed-step RK4 compiled with numba, cases in parallel."""

    name: ClassVar[str] = "analytic-rk4"
    equations: Equations = choices.DEFAULT_EQUATIONS
    """``derived`` (verified) or ``printed`` eqs (1)–(3)."""
    timestep_s: float | None = None
    """RK4 step [s]; ``None``: :data:`~agrosim.choices.RK4_TIMESTEP_S`, refined for a plan whose
    fastest mode needs it. Halving the default changes the Table 1 maxima by 9e-8 relative
    (measured); the engine agrees with MuJoCo to < 1e-5 relative (tests/test_batch.py)."""
    sample_period_s: float = choices.SAMPLE_PERIOD_S
    """Spacing of the samples the maxima are taken over [s] — the same grid as the other
    engines', so that their maxima are comparable."""
    nthread: int | None = None
    """numba threads of the kernel (default: numba's, one per core)."""
    check_step: bool = True
    """Check (or choose) the step against each plan's fastest mode (see
    :class:`~agrosim.engines.mujoco.MujocoEngine`)."""

    def __post_init__(self) -> None:
        choices.EQUATIONS.check(self.equations)
        steps_per_sample(self.sample_period_s, self.default_step_s)
        if self.nthread is not None:
            check_threads(self.nthread, "kernel threads")

    @property
    def default_step_s(self) -> float:
        """The step given, or the engine's default [s]."""
        return self.timestep_s if self.timestep_s is not None else choices.RK4_TIMESTEP_S

    def describe(self, timestep_s: float | None = None) -> str:
        """One line naming the method, its step (``timestep_s``, else the default), equations."""
        step = timestep_s if timestep_s is not None else self.default_step_s
        return f"RK4 (numba), step {step * 1e3:.4g} ms, {self.equations} equations"

    def step_for(self, case: Case | Outline) -> Step:
        """The step this engine takes for ``case`` (:func:`~agrosim.engines.stepping.choose_step`).

        Raises:
            LimitError: the step given is too large for the plan's fastest mode.
        """
        if not self.check_step:
            return Step(self.default_step_s, self.default_step_s, 0.0, choices.RK4_MAX_STEP_RATE)
        return choose_step(
            as_outline(case),
            self.timestep_s,
            choices.RK4_TIMESTEP_S,
            choices.RK4_MAX_STEP_RATE,
            self.sample_period_s,
            "the RK4 engine",
        )

    def check(self, case: Case) -> Step:  # noqa: D102
        plan = as_plan(case)
        step = self.step_for(plan)
        self._check_memory([plan], step.timestep_s, record=True)
        return step

    def simulate(self, case: Case) -> SimulationResult:
        """Simulate one case; returns its time series."""
        plan = as_plan(case)
        step = self.step_for(plan)
        run = self._run([plan], step.timestep_s, record=True)
        return self._result(plan, step, run, 0, run.t_samples.size)

    def simulate_each(self, cases: Sequence[Case]) -> list[SimulationResult]:
        """Simulate every case at once and return each one's time series (up to its own end).

        The batch in time-series mode: one compiled call over the cores per step size and drive
        model, like :meth:`simulate_batch`, but keeping every sample (memory grows with cases ×
        samples).
        """
        plans = [as_plan(c) for c in cases]
        steps = [self.step_for(p) for p in plans]
        out: list[SimulationResult | None] = [None] * len(plans)
        for (dt, _), idx in self._groups(plans, steps).items():
            run = self._run([plans[i] for i in idx], dt, record=True)
            for j, i in enumerate(idx):
                n = math.floor(plans[i].end_time_s / self.sample_period_s + 1e-9) + 1
                out[i] = self._result(plans[i], steps[i], run, j, n)
        return [r for r in out if r is not None]

    def _result(self, plan: Plan, step: Step, run: _Run, j: int, n: int) -> SimulationResult:
        """Case ``j`` of ``run`` as a time series over its first ``n`` samples."""
        t = run.t_samples[:n]
        values = plan.command.values(t)
        settings = {
            "method": "RK4",
            "timestep_s": step.timestep_s,
            "timestep_refined": step.refined,
            "equations": self.equations,
            "sample_period_s": self.sample_period_s,
            **plan.drive_settings(),
        }
        y = run.samples[j, :n]
        q = y[:, 0:3]
        series = None
        drive = plan.two_inertia
        if drive is not None:
            settings["switches"] = int(run.switches[j])
            u = run.u_samples[j, :n]
            series = DriveSeries(
                y[:, 3:6],
                y[:, 9:12],
                u,
                motor_torque(drive, u),
                drive.tau_max,
                drive.speed_max,
                run.saturated[j],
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

    @staticmethod
    def _groups(
        plans: Sequence[Plan], steps: Sequence[Step]
    ) -> dict[tuple[float, bool], list[int]]:
        """Case indices by (step, two-inertia drive): one kernel call each."""
        groups: dict[tuple[float, bool], list[int]] = {}
        for i, (p, st) in enumerate(zip(plans, steps, strict=True)):
            groups.setdefault((st.timestep_s, p.two_inertia is not None), []).append(i)
        return groups

    def simulate_batch(self, cases: Sequence[Case]) -> BatchResult:
        """Simulate every case, one kernel call per step size and drive model; the maxima."""
        plans = [as_plan(c) for c in cases]
        steps = [self.step_for(p) for p in plans]
        parts = []
        for (dt, two), idx in self._groups(plans, steps).items():
            group = [plans[i] for i in idx]
            run = self._run(group, dt, record=False)
            T = np.array([p.duration_s for p in group])
            drive = (
                (run.peak_torque, run.saturated / T[:, None], run.peak_speed)
                if two
                else (None, None, None)
            )
            parts.append((idx, BatchResult(T, run.motion, run.total, run.final, run.norm, *drive)))
        return BatchResult.merge(parts, len(plans))

    def memory_bytes(
        self, plans: Sequence[Outline], timestep_s: float, record: bool
    ) -> tuple[float, int, int]:
        """(estimated peak memory [bytes], steps, samples) of one kernel call over ``plans``.

        Per case and step of its own (each case runs to its own end): the step table the kernel
        reads, the cases' tables one after another (:func:`~agrosim.control.command.table_bytes`:
        6 channels for the paper's drive, 9 for a two-inertia drive); the table being built
        (twice that, and the block being sampled). Per case and sample: the commanded P and,
        for a time series, the samples (tests/test_budget.py checks the estimate against
        ``tracemalloc``).
        """
        stride = steps_per_sample(self.sample_period_s, timestep_s)
        own = [math.floor(p.end_time_s / self.sample_period_s + 1e-9) * stride for p in plans]
        nstep = max(own)
        nsample = nstep // stride + 1
        B = len(plans)
        two = any(p.two_inertia is not None for p in plans)
        per_step = table_bytes(9 if two else 6)
        kept = sum(own) * per_step + B * nsample * 3 * FLOAT_BYTES
        building = 2 * nstep * per_step + sampling_bytes(2 * nstep + 1)
        per_sample = SAMPLE_OUT_BYTES + (DRIVE_SAMPLE_BYTES if two else 0)
        outputs = nsample * per_sample if record else 0
        return kept + max(building, outputs), nstep, nsample

    def _check_memory(self, plans: Sequence[Outline], dt: float, record: bool) -> int:
        need, nstep, nsample = self.memory_bytes(plans, dt, record)
        B = len(plans)
        check_memory(
            need,
            f"the RK4 engine on {B} case{'s' if B != 1 else ''} ({format_count(nstep)} steps of "
            f"{dt:.4g} s"
            f"{' each' if B != 1 else ''}, {format_count(nsample)} samples)",
        )
        return nstep

    def _run(self, plans: list[Plan], dt: float, record: bool) -> _Run:
        B = len(plans)
        two = plans[0].two_inertia is not None
        if self.equations == "printed" and (two or any(p.scenario.payload_kg for p in plans)):
            raise ScenarioError(
                "the printed equations (1)-(3) assume the paper's links and drive; use the "
                "derived equations with a payload or a two-inertia drive"
            )
        nstep = self._check_memory(plans, dt, record)
        stride = steps_per_sample(self.sample_period_s, dt)
        ends = np.array([p.end_time_s for p in plans])
        t_samples = sample_times(float(ends.max()), self.sample_period_s)
        assert nstep == (t_samples.size - 1) * stride
        # Each case's command up to its own end only (the kernel stops there): in a batch of
        # mixed durations the short cases do not pay for the longest one. The cases' tables are
        # built one after another into one table the kernel slices by ``offsets`` (no copy).
        own = [
            min(t_samples.size - 1, math.floor(p.end_time_s / self.sample_period_s + 1e-9))
            for p in plans
        ]
        offsets = np.zeros(B + 1, dtype=np.int64)
        offsets[1:] = np.cumsum(
            [p.command.step_intervals(dt, n * stride) for p, n in zip(plans, own, strict=True)]
        )
        joined = StepTable.empty(int(offsets[-1]), plans[0].command.channels)
        p_cmd = np.empty((B, t_samples.size, 3))
        for i, (plan, n) in enumerate(zip(plans, own, strict=True)):
            rows = joined.rows(int(offsets[i]), int(offsets[i + 1]))
            plan.command.step_table(dt, n * stride, into=rows)
            # P rests at the line's end by then: its later samples (never read) repeat the last.
            p_cmd[i, : n + 1] = plan.p_cmd(t_samples[: n + 1])
            p_cmd[i, n + 1 :] = p_cmd[i, n]
        starts, lengths, node_step = joined.starts, joined.lengths, joined.step
        table = joined.values
        motion, total, final = np.zeros((B, 3)), np.zeros((B, 3)), np.zeros((B, 3))
        norm = np.zeros(B)
        diverged = np.empty(B)
        ns = t_samples.size
        nthread = self.nthread if self.nthread is not None else current_limits().kernel_threads
        sample_period = self.sample_period_s

        def threads() -> None:
            if nthread is not None:
                numba.set_num_threads(nthread)  # per calling thread

        if not two:
            params = np.array(
                [
                    case_parameters(p.arm, p.stiffness_nm_per_rad, p.damping_nms_per_rad, p)
                    for p in plans
                ]
            )
            q0 = np.array([p.q0 for p in plans])
            q_samples = np.zeros((B, ns, 3)) if record else np.zeros((1, 1, 3))
            printed = self.equations == "printed"

            def paper() -> None:
                threads()
                kernel.integrate(
                    params, q0, offsets, lengths, table, node_step, p_cmd, sample_period, stride,
                    printed, motion, total, final, norm, diverged, record, q_samples,
                )  # fmt: skip

            run_interruptible(paper)
            self._raise(plans, diverged, dt)
            samples = np.concatenate([q_samples, np.zeros_like(q_samples)], axis=-1)
            empty = np.zeros((B, 3))
            return _Run(t_samples, motion, total, final, norm, samples, empty, empty, empty,
                        empty, np.zeros(B, dtype=np.int64))  # fmt: skip
        params = np.array([two_inertia_parameters(p) for p in plans])
        y0 = np.array([p.state0 for p in plans])
        peak_torque, saturated, peak_speed = np.zeros((B, 3)), np.zeros((B, 3)), np.zeros((B, 3))
        switches = np.zeros(B, dtype=np.int64)
        y_samples = np.zeros((B, ns, STATE_SIZE)) if record else np.zeros((1, 1, STATE_SIZE))
        u_samples = np.zeros((B, ns, 3)) if record else np.zeros((1, 1, 3))

        def two_inertia() -> None:
            threads()
            kernel_two_inertia.integrate(
                params, y0, offsets, starts, lengths, table, node_step, p_cmd, sample_period,
                stride, choices.RK4_SUBSTEPS_MAX, motion, total, final, norm, diverged, peak_torque,
                saturated, peak_speed, switches, record, y_samples, u_samples,
            )  # fmt: skip

        run_interruptible(two_inertia)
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
                f"{name}: the torque clip switched more than {choices.RK4_SUBSTEPS_MAX} times "
                "in one step of the RK4 engine (it chatters)"
            )
        raise SimulationError(
            f"{name} diverged in the RK4 engine at t = {diverged[i]:.6g} s with a step of "
            f"{dt:.4g} s"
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

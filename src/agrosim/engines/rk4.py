"""Batched analytic engine: the verified equations of motion, fixed-step RK4, many cases at once.

Every case is integrated by classic RK4 in the compiled kernel (:mod:`agrosim.engines.kernel`),
cases in parallel over the cores: the drive command is exact at every stage time (the plan's
command at each step's start, middle and end), so the scheme is fourth-order. Cases may differ
in path, speed, stiffness, damping and its reading, and payload; each case stops counting at its
own end time T + tail. A batch keeps only the error maxima, never every time series, so memory
grows with the batch size, not with the number of batches; a single case keeps its time series.

The step is chosen or checked against each plan's fastest mode (:mod:`agrosim.engines.stepping`,
:data:`agrosim.choices.RK4_MAX_STEP_RATE`) and the run's memory checked before anything is
allocated (:mod:`agrosim.scenario.budget`). The kernel runs on ``nthread`` numba threads.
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
from agrosim.control.command import KEPT_BYTES, sampling_bytes
from agrosim.engines import kernel
from agrosim.engines.base import (
    BatchResult,
    Case,
    EngineBase,
    SimulationResult,
    run_interruptible,
)
from agrosim.engines.sampling import sample_times, steps_per_sample
from agrosim.engines.stepping import Step, choose_step
from agrosim.errors import ScenarioError, SimulationError
from agrosim.model import ArmParameters
from agrosim.physics.kinematics import forward
from agrosim.plan import Outline, Plan, as_outline, as_plan
from agrosim.scenario.budget import FLOAT_BYTES, check_memory, check_threads, format_count

Array = NDArray[np.float64]
SAMPLE_OUT_BYTES = 800
"""Memory per output sample of one case's time series [bytes] (as for MuJoCo)."""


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
        return self._result(plan, step, run.t_samples, run.q_samples[0])

    def simulate_each(self, cases: Sequence[Case]) -> list[SimulationResult]:
        """Simulate every case at once and return each one's time series (up to its own end).

        The batch in time-series mode: one compiled call over the cores per step size, like
        :meth:`simulate_batch`, but keeping every sample (memory grows with cases × samples).
        """
        plans = [as_plan(c) for c in cases]
        groups: dict[float, list[int]] = {}
        steps = [self.step_for(p) for p in plans]
        for i, st in enumerate(steps):
            groups.setdefault(st.timestep_s, []).append(i)
        out: list[SimulationResult | None] = [None] * len(plans)
        for dt, idx in groups.items():
            group = [plans[i] for i in idx]
            run = self._run(group, dt, record=True)
            for i, q in zip(idx, run.q_samples, strict=True):
                n = math.floor(plans[i].end_time_s / self.sample_period_s + 1e-9) + 1
                out[i] = self._result(plans[i], steps[i], run.t_samples[:n], q[:n])
        return [r for r in out if r is not None]

    def _result(self, plan: Plan, step: Step, t: Array, q: Array) -> SimulationResult:
        q_cmd, _ = plan.command.sample(t)
        settings = {
            "method": "RK4",
            "timestep_s": step.timestep_s,
            "timestep_refined": step.refined,
            "equations": self.equations,
            "sample_period_s": self.sample_period_s,
            **plan.drive_settings(),
        }
        return SimulationResult(
            self.name,
            plan.scenario,
            plan.duration_s,
            t,
            plan.p_cmd(t),
            forward(plan.arm, q),
            q_cmd,
            q,
            settings,
        )

    def simulate_batch(self, cases: Sequence[Case]) -> BatchResult:
        """Simulate every case, one kernel call per step size; returns the error maxima."""
        plans = [as_plan(c) for c in cases]
        groups: dict[float, list[int]] = {}
        for i, p in enumerate(plans):
            groups.setdefault(self.step_for(p).timestep_s, []).append(i)
        parts = []
        for dt, idx in groups.items():
            group = [plans[i] for i in idx]
            run = self._run(group, dt, record=False)
            durations = np.array([p.duration_s for p in group])
            parts.append((idx, BatchResult(durations, run.motion, run.total, run.final, run.norm)))
        return BatchResult.merge(parts, len(plans))

    def memory_bytes(
        self, plans: Sequence[Outline], timestep_s: float, record: bool
    ) -> tuple[float, int, int]:
        """(estimated peak memory [bytes], steps, samples) of one kernel call over ``plans``.

        Per case and half step: the command (θ_cmd, θ̇_cmd) the kernel reads and the grid each
        case keeps; the grid being built; the commanded P and, for a time series, the samples
        (tests/test_budget.py checks the estimate against ``tracemalloc``).
        """
        stride = steps_per_sample(self.sample_period_s, timestep_s)
        end = max(p.end_time_s for p in plans)
        nsample = math.floor(end / self.sample_period_s + 1e-9) + 1
        nstep = (nsample - 1) * stride
        B = len(plans)
        per_case = (2 * nstep + 1) * 2 * KEPT_BYTES + nsample * 3 * FLOAT_BYTES
        building = sampling_bytes(2 * nstep + 1)
        outputs = nsample * SAMPLE_OUT_BYTES if record else 0
        return B * per_case + max(building, outputs), nstep, nsample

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
        if self.equations == "printed" and any(p.scenario.payload_kg for p in plans):
            raise ScenarioError(
                "the printed equations (1)-(3) assume the paper's links; use the derived "
                "equations with a payload"
            )
        nstep = self._check_memory(plans, dt, record)
        stride = steps_per_sample(self.sample_period_s, dt)
        ends = np.array([p.end_time_s for p in plans])
        t_samples = sample_times(float(ends.max()), self.sample_period_s)
        assert nstep == (t_samples.size - 1) * stride
        nhalf = 2 * nstep + 1  # RK4 stage times: every half step
        params = np.empty((B, kernel.N_PARAMS))
        q0 = np.empty((B, 3))
        q_cmd = np.empty((B, nhalf, 3))
        qd_cmd = np.empty_like(q_cmd)
        p_cmd = np.empty((B, t_samples.size, 3))
        for i, plan in enumerate(plans):
            # Each case's command up to its own end only (the kernel stops there), then held:
            # in a batch of mixed durations the short cases do not pay for the longest one.
            own = min(t_samples.size - 1, math.floor(plan.end_time_s / self.sample_period_s + 1e-9))
            q, qd = plan.command.half_steps(dt, own * stride)
            q_cmd[i, : q.shape[0]], q_cmd[i, q.shape[0] :] = q, q[-1]
            qd_cmd[i, : qd.shape[0]], qd_cmd[i, qd.shape[0] :] = qd, qd[-1]
            p_cmd[i] = plan.p_cmd(t_samples)
            params[i] = case_parameters(
                plan.arm, plan.stiffness_nm_per_rad, plan.damping_nms_per_rad, plan
            )
            q0[i] = plan.q0
        motion, total, final = np.zeros((B, 3)), np.zeros((B, 3)), np.zeros((B, 3))
        norm = np.zeros(B)
        diverged = np.empty(B)
        q_samples = np.zeros((B, t_samples.size, 3)) if record else np.zeros((1, 1, 3))
        printed = self.equations == "printed"
        nthread = self.nthread

        def integrate() -> None:
            if nthread is not None:
                numba.set_num_threads(nthread)  # per calling thread
            kernel.integrate(
                params,
                q0,
                q_cmd,
                qd_cmd,
                p_cmd,
                dt,
                stride,
                printed,
                motion,
                total,
                final,
                norm,
                diverged,
                record,
                q_samples,
            )

        run_interruptible(integrate)
        bad = np.flatnonzero(diverged >= 0)
        if bad.size:
            i = int(bad[0])
            raise SimulationError(
                f"{plans[i].scenario.name} diverged in the RK4 engine at t = "
                f"{diverged[i]:.6g} s with a step of {dt:.4g} s"
            )
        return _Run(t_samples, motion, total, final, norm, q_samples)


@dataclass(frozen=True)
class _Run:
    t_samples: Array
    motion: Array
    total: Array
    final: Array
    norm: Array
    q_samples: Array


def case_parameters(arm: ArmParameters, k: Array, c: Array, plan: Plan) -> Array:
    """One row of the kernel's parameter table (layout in :mod:`agrosim.engines.kernel`)."""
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

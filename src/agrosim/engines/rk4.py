"""Batched analytic engine: the verified equations of motion, fixed-step RK4, many cases at once.

Every case is integrated by classic RK4 in the compiled kernel (:mod:`agrosim.engines.kernel`),
cases in parallel over the cores: the drive command is exact at every stage time (the plan's
command at each step's start, middle and end), so the scheme is fourth-order. Cases may differ
in path, speed, stiffness, damping and its reading, and payload; each case stops counting at its
own end time T + tail. A batch keeps only the error maxima, never every time series, so memory
grows with the batch size, not with the number of batches; a single case keeps its time series.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from agrosim import choices
from agrosim.choices import Equations
from agrosim.engines import kernel
from agrosim.engines.base import BatchResult, Case, EngineBase, SimulationResult
from agrosim.engines.sampling import sample_times, steps_per_sample
from agrosim.errors import ScenarioError, SimulationError
from agrosim.model import ArmParameters
from agrosim.physics.kinematics import forward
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
        return self._result(plan, run.t_samples, run.q_samples[0])

    def simulate_each(self, cases: Sequence[Case]) -> list[SimulationResult]:
        """Simulate every case at once and return each one's time series (up to its own end).

        The batch in time-series mode: one compiled call over the cores, like
        :meth:`simulate_batch`, but keeping every sample (memory grows with cases × samples).
        """
        plans = [as_plan(c) for c in cases]
        run = self._run(plans, record=True)
        out = []
        for plan, q in zip(plans, run.q_samples, strict=True):
            n = math.floor(plan.end_time_s / self.sample_period_s + 1e-9) + 1
            t, q = run.t_samples[:n], q[:n]
            out.append(self._result(plan, t, q))
        return out

    def _result(self, plan: Plan, t: Array, q: Array) -> SimulationResult:
        q_cmd, _ = plan.command.sample(t)
        settings = {
            "method": "RK4",
            "timestep_s": self.timestep_s,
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
        """Simulate every case at once; returns the error maxima."""
        plans = [as_plan(c) for c in cases]
        run = self._run(plans, record=False)
        return BatchResult(
            np.array([p.duration_s for p in plans]),
            run.motion,
            run.total,
            run.final,
            run.norm,
        )

    def _run(self, plans: list[Plan], record: bool) -> _Run:
        B = len(plans)
        if self.equations == "printed" and any(p.scenario.payload_kg for p in plans):
            raise ScenarioError(
                "the printed equations (1)-(3) assume the paper's links; use the derived "
                "equations with a payload"
            )
        dt = self.timestep_s
        stride = steps_per_sample(self.sample_period_s, dt)
        ends = np.array([p.end_time_s for p in plans])
        t_samples = sample_times(float(ends.max()), self.sample_period_s)
        nstep = (t_samples.size - 1) * stride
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
        kernel.integrate(
            params,
            q0,
            q_cmd,
            qd_cmd,
            p_cmd,
            dt,
            stride,
            self.equations == "printed",
            motion,
            total,
            final,
            norm,
            diverged,
            record,
            q_samples,
        )
        bad = np.flatnonzero(diverged >= 0)
        if bad.size:
            i = int(bad[0])
            raise SimulationError(
                f"case {i} ({plans[i].scenario.name}) diverged at t = {diverged[i]:.6g} s: the "
                f"RK4 step {dt:g} s is too large for its drives' stiffness and damping"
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

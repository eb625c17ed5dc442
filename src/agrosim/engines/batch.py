"""Batched analytic engine: the verified equations of motion, fixed-step RK4, many cases at once.

Every case is integrated by classic RK4 in the compiled kernel (:mod:`agrosim.engines.kernel`),
cases in parallel over the cores: the drive command is exact at every stage time (precomputed
from the path's IK, vectorised over time, at each step's start, middle and end), so the scheme is
fourth-order. Cases may differ in path,
speed, stiffness, damping and its reading, and payload; each case stops counting at its own
end time T + tail. Only the error maxima are kept, never every time series, so memory grows with
the batch size, not with the number of batches.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from agrosim.command import DriveCommand, half_step_command
from agrosim.compensation import effective_drive
from agrosim.dynamics import Equations
from agrosim.engines import kernel
from agrosim.engines.grid import DEFAULT_SAMPLE_PERIOD_S, sample_times, steps_per_sample
from agrosim.equilibrium import static_equilibrium
from agrosim.errors import ScenarioError, SimulationError
from agrosim.model import ArmParameters, load_parameters
from agrosim.scenario import Scenario

DEFAULT_BATCH_TIMESTEP_S = 5e-4
"""RK4 step of the batched engine [s]. Halving it changes the Table 1 maxima by 9e-8 relative
(measured); the engine agrees with MuJoCo to < 1e-5 relative (tests/test_batch.py)."""

Array = NDArray[np.float64]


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


def simulate_batch(
    scenarios: Sequence[Scenario],
    arm: ArmParameters | None = None,
    payload_kg: Sequence[float] | None = None,
    equations: Equations = "derived",
    timestep_s: float = DEFAULT_BATCH_TIMESTEP_S,
    sample_period_s: float = DEFAULT_SAMPLE_PERIOD_S,
) -> BatchResult:
    """Simulate every scenario with the analytic model, all at once.

    Args:
        scenarios: The cases (B of them).
        arm: Arm parameters (default: read from the model file).
        payload_kg: Point mass at P per case [kg] (default none).
        equations: ``derived`` (verified) or ``printed`` eqs (1)–(3).
        timestep_s: RK4 step [s].
        sample_period_s: Spacing of the samples the maxima are taken over [s] — the same grid
            as the other engines', so that their maxima are comparable.

    Returns:
        The maxima per case.
    """
    base = arm if arm is not None else load_parameters()
    B = len(scenarios)
    payload = np.zeros(B) if payload_kg is None else np.asarray(payload_kg, dtype=float)
    if equations == "printed" and np.any(payload != 0):
        raise ScenarioError(
            "the printed equations (1)-(3) assume the paper's links; use "
            "equations='derived' with a payload"
        )
    if equations not in ("derived", "printed"):
        raise ScenarioError(f"equations {equations!r} is unknown; use 'derived' or 'printed'")
    stride = steps_per_sample(sample_period_s, timestep_s)
    ends = np.array([s.end_time_s for s in scenarios])
    t_samples = sample_times(float(ends.max()), sample_period_s)
    nstep = (t_samples.size - 1) * stride
    t_half = 0.5 * timestep_s * np.arange(2 * nstep + 1)  # RK4 stage times: every half step
    params = np.empty((B, kernel.N_PARAMS))
    q0 = np.empty((B, 3))
    q_cmd = np.empty((B, t_half.size, 3))
    qd_cmd = np.empty_like(q_cmd)
    p_cmd = np.empty((B, t_samples.size, 3))
    for i, s in enumerate(scenarios):
        a = base.with_payload(float(payload[i]))
        s.check(a)
        # Each case's command up to its own end only (the kernel stops there), then held:
        # in a batch of mixed durations the short cases do not pay for the longest one.
        own = min(t_samples.size - 1, math.floor(s.end_time_s / sample_period_s + 1e-9)) * stride
        q, qd = half_step_command(s, base, timestep_s, own)  # the controller knows no payload
        q_cmd[i, : q.shape[0]], q_cmd[i, q.shape[0] :] = q, q[-1]
        qd_cmd[i, : qd.shape[0]], qd_cmd[i, qd.shape[0] :] = qd, qd[-1]
        p_cmd[i] = s.path.evaluate(t_samples)[0]
        k, c = effective_drive(s, base)
        params[i] = case_parameters(a, k, c, s)
        rest = DriveCommand(s, base).at_rest()
        q0[i] = static_equilibrium(a, rest, k) if s.initial == "equilibrium" else rest
    motion, total, final, norm = np.zeros((B, 3)), np.zeros((B, 3)), np.zeros((B, 3)), np.zeros(B)
    diverged = np.empty(B)
    kernel.integrate(
        params,
        q0,
        q_cmd,
        qd_cmd,
        p_cmd,
        timestep_s,
        stride,
        equations == "printed",
        motion,
        total,
        final,
        norm,
        diverged,
    )
    bad = np.flatnonzero(diverged >= 0)
    if bad.size:
        i = int(bad[0])
        raise SimulationError(
            f"case {i} ({scenarios[i].name}) diverged at t = {diverged[i]:.6g} "
            "s; reduce the timestep or check k and c"
        )
    return BatchResult(np.array([s.duration_s for s in scenarios]), motion, total, final, norm)


def case_parameters(arm: ArmParameters, k: Array, c: Array, s: Scenario) -> Array:
    """One row of the kernel's parameter table (layout in :mod:`agrosim.engines.kernel`)."""
    row = np.empty(kernel.N_PARAMS)
    row[kernel.J_Y1], row[kernel.J_X2], row[kernel.J_Y2] = arm.J_Y1, arm.J_X2, arm.J_Y2
    row[kernel.J_Z2], row[kernel.J_X3], row[kernel.J_Y3] = arm.J_Z2, arm.J_X3, arm.J_Y3
    row[kernel.J_Z3], row[kernel.M2], row[kernel.M3] = arm.J_Z3, arm.m2, arm.m3
    row[kernel.R2], row[kernel.R3], row[kernel.L2] = arm.r2, arm.r3, arm.l2
    row[kernel.L3], row[kernel.LAM], row[kernel.G] = arm.l3, arm.lambda1, arm.g
    row[kernel.K1 : kernel.K3 + 1] = k
    row[kernel.C1 : kernel.C3 + 1] = c
    row[kernel.RELATIVE] = 1.0 if s.damping == "relative" else 0.0
    row[kernel.T_MOTION], row[kernel.T_END] = s.duration_s, s.end_time_s
    return row

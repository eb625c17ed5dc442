"""Batched analytic engine: the verified equations of motion, fixed-step RK4, many cases at once.

Every case of a batch is integrated in lockstep by one vectorised RK4 over arrays (B, 3): the
drive command is exact at every stage time (precomputed from the path's IK, vectorised over time,
at the step's start, middle and end), so the scheme is fourth-order. Cases may differ in path,
speed, stiffness, damping and its reading, and payload; each case stops counting at its own
end time T + tail. Only the error maxima are kept, never every time series, so memory grows with
the batch size, not with the number of batches.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from agrosim.command import DriveCommand
from agrosim.dynamics import Equations, terms
from agrosim.engines.grid import DEFAULT_SAMPLE_PERIOD_S, sample_times, steps_per_sample
from agrosim.equilibrium import static_equilibrium
from agrosim.errors import SimulationError
from agrosim.kinematics import forward
from agrosim.model import ArmParameters, load_parameters, stack_parameters
from agrosim.scenario import Scenario

DEFAULT_BATCH_TIMESTEP_S = 2.5e-4
"""RK4 step of the batched engine [s]; the max errors then agree with the adaptive engine to
< 1e-6 relative (tests/test_batch.py)."""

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
    arms = [base.with_payload(float(mp)) for mp in payload]
    batch = stack_parameters(arms)
    stride = steps_per_sample(sample_period_s, timestep_s)
    ends = np.array([s.end_time_s for s in scenarios])
    T = np.array([s.duration_s for s in scenarios])
    t_samples = sample_times(float(ends.max()), sample_period_s)
    nstep = (t_samples.size - 1) * stride
    # Stage times: step start, middle and end, i.e. every half step.
    t_half = 0.5 * timestep_s * np.arange(2 * nstep + 1)
    q_cmd = np.empty((t_half.size, B, 3))
    qd_cmd = np.empty_like(q_cmd)
    p_cmd = np.empty((t_samples.size, B, 3))
    k = np.empty((B, 3))
    c = np.empty((B, 3))
    relative = np.empty((B, 1))
    q = np.empty((B, 3))
    for i, (s, a) in enumerate(zip(scenarios, arms, strict=True)):
        s.check(a)
        q_cmd[:, i], qd_cmd[:, i] = DriveCommand(s, a).sample(t_half)
        p_cmd[:, i] = s.path.evaluate(t_samples)[0]
        k[i], c[i] = s.drive_parameters(a)
        relative[i] = 1.0 if s.damping == "relative" else 0.0
        q[i] = (
            static_equilibrium(a, q_cmd[0, i], k[i]) if s.initial == "equilibrium" else q_cmd[0, i]
        )
    qd = np.zeros((B, 3))

    def accel(q: Array, qd: Array, j: int) -> Array:
        # Kelvin–Voigt drives (agrosim.drives): k(θc − θ) + c(r θ̇c − θ̇), r = 1 relative, 0 absolute.
        tau = k * (q_cmd[j] - q) + c * (relative * qd_cmd[j] - qd)
        M, h, G = terms(batch, q, qd, equations)
        return np.linalg.solve(M, (tau - h - G)[..., None])[..., 0]

    motion = np.zeros((B, 3))
    total = np.zeros((B, 3))
    final = np.zeros((B, 3))
    final_index = np.rint(ends / sample_period_s).astype(int)
    dt = timestep_s

    def record(n_sample: int) -> None:
        t = t_samples[n_sample]
        e = forward(batch, q) - p_cmd[n_sample]
        np.maximum(motion, np.where((t <= T + 1e-12)[:, None], np.abs(e), 0.0), out=motion)
        np.maximum(total, np.where((t <= ends + 1e-12)[:, None], np.abs(e), 0.0), out=total)
        at_end = final_index == n_sample
        final[at_end] = e[at_end]

    record(0)
    for n in range(nstep):
        j = 2 * n
        a1 = accel(q, qd, j)
        a2 = accel(q + 0.5 * dt * qd, qd + 0.5 * dt * a1, j + 1)
        qd2 = qd + 0.5 * dt * a1
        a3 = accel(q + 0.5 * dt * qd2, qd + 0.5 * dt * a2, j + 1)
        qd3 = qd + 0.5 * dt * a2
        a4 = accel(q + dt * qd3, qd + dt * a3, j + 2)
        qd4 = qd + dt * a3
        q = q + dt / 6 * (qd + 2 * qd2 + 2 * qd3 + qd4)
        qd = qd + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        if (n + 1) % stride == 0:
            if not np.all(np.isfinite(q)):
                raise SimulationError(
                    f"the batched simulation diverged at t = {(n + 1) * dt:.6g}"
                    " s; reduce the timestep or check k and c"
                )
            record((n + 1) // stride)
    return BatchResult(T, motion, total, final)

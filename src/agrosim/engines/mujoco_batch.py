"""MuJoCo sweep path: many cases in one multithreaded ``mujoco.rollout`` call.

Cases that differ in stiffness, damping, damper reading or payload are separate ``MjModel``
copies edited in place (same size signature, so one rollout takes them all); their controls are
the cached half-step command (:func:`agrosim.command.half_step_command`), vectorised, no per-step
Python. Output buffers are allocated once per chunk shape and reused, and only the error maxima
leave this module.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

from agrosim.command import DriveCommand
from agrosim.engines.batch import BatchResult
from agrosim.engines.grid import DEFAULT_SAMPLE_PERIOD_S, sample_times, steps_per_sample
from agrosim.engines.mujoco import (
    DEFAULT_INTEGRATOR,
    DEFAULT_TIMESTEP_S,
    Integrator,
    initial_state,
    prepare_model,
    step_controls,
)
from agrosim.errors import SimulationError
from agrosim.model import load_parameters
from agrosim.scenario import Scenario


def default_threads() -> int:
    """One rollout thread per core."""
    return os.cpu_count() or 1


def simulate_mujoco_batch(
    scenarios: Sequence[Scenario],
    payload_kg: Sequence[float] | None = None,
    path: str | Path | None = None,
    timestep_s: float = DEFAULT_TIMESTEP_S,
    integrator: Integrator = DEFAULT_INTEGRATOR,
    sample_period_s: float = DEFAULT_SAMPLE_PERIOD_S,
    nthread: int | None = None,
    pool: rollout.Rollout | None = None,
) -> BatchResult:
    """Simulate every scenario in MuJoCo with one ``rollout`` call; returns the error maxima.

    Args:
        scenarios: The cases.
        payload_kg: Point mass at P per case [kg] (default none).
        path: MJCF file of the arm.
        timestep_s: Integration step [s].
        integrator: MuJoCo integrator.
        sample_period_s: Spacing of the samples the maxima are taken over [s].
        nthread: Rollout threads (default one per core); ignored when ``pool`` is given.
        pool: A persistent ``rollout.Rollout`` thread pool to reuse across calls.
    """
    B = len(scenarios)
    payload = np.zeros(B) if payload_kg is None else np.asarray(payload_kg, dtype=float)
    stride = steps_per_sample(sample_period_s, timestep_s)
    ends = np.array([s.end_time_s for s in scenarios])
    T = np.array([s.duration_s for s in scenarios])
    t_samples = sample_times(float(ends.max()), sample_period_s)
    nsample = t_samples.size
    nstep = (nsample - 1) * stride + 1  # +1: the sensor reads P at the start of each step
    models, controls, states0 = [], np.empty((B, nstep, 6)), None
    p_cmd = np.empty((B, nsample, 3))
    arm = load_parameters(path)  # geometry for IK; a payload changes only link 3's inertia
    scratch = None
    for i, s in enumerate(scenarios):
        m = prepare_model(s, path, timestep_s, integrator, float(payload[i]))
        scratch = scratch if scratch is not None else mujoco.MjData(m)
        s.check(arm)
        # Controls up to the case's own last sample, then held (masked out of the maxima).
        own = min(nsample - 1, math.floor(s.end_time_s / sample_period_s + 1e-9)) * stride + 1
        controls[i, :own] = step_controls(s, arm, timestep_s, own)
        controls[i, own:] = controls[i, own - 1]
        p_cmd[i] = s.path.evaluate(t_samples)[0]
        x0 = initial_state(m, s, DriveCommand(s, arm).at_rest(), controls[i, 0], scratch)
        if states0 is None:
            states0 = np.empty((B, x0.size))
        states0[i] = x0
        models.append(m)
    if pool is not None:
        threads = pool.nthread
    else:
        threads = nthread if nthread is not None else default_threads()
    datas = [mujoco.MjData(models[0]) for _ in range(max(1, threads))]
    own = pool is None
    pool = pool if pool is not None else rollout.Rollout(nthread=threads)
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda _msg: None)  # reported below, as one line
    try:
        assert states0 is not None  # at least one case
        state = np.empty((B, nstep, states0.shape[1]))
        sensordata = np.empty((B, nstep, models[0].nsensordata))
        pool.rollout(
            models,
            datas,
            states0,
            controls,
            state=state,
            sensordata=sensordata,
            nstep=nstep,
            skip_checks=True,
        )
    finally:
        mujoco.set_mju_user_warning(previous)
        if own:
            pool.close()
    _check(datas, state, timestep_s, scenarios)
    e = sensordata[:, ::stride, :3] - p_cmd
    del state, sensordata
    in_motion = t_samples[None, :] <= T[:, None] + 1e-12
    in_run = t_samples[None, :] <= ends[:, None] + 1e-12
    abs_e = np.abs(e)
    motion = np.where(in_motion[..., None], abs_e, 0.0).max(axis=1)
    total = np.where(in_run[..., None], abs_e, 0.0).max(axis=1)
    last = np.floor(ends / sample_period_s + 1e-9).astype(int)
    final = e[np.arange(B), last]
    norm = np.where(in_motion, np.linalg.norm(e, axis=-1), 0.0).max(axis=1)
    return BatchResult(T, motion, total, final, norm)


def _check(
    datas: list[mujoco.MjData], state: np.ndarray, timestep_s: float, scenarios: Sequence[Scenario]
) -> None:
    """Raise naming the first case whose clock jumped back (MuJoCo reset it) or went non-finite."""
    warned = any(d.warning[i].number for d in datas for i in range(mujoco.mjtWarning.mjNWARNING))
    expected = timestep_s * np.arange(1, state.shape[1] + 1)
    bad_time = np.abs(state[:, :, 0] - expected) > 0.5 * timestep_s
    bad = bad_time | ~np.isfinite(state).all(axis=-1)
    if warned or bad.any():
        if not bad.any():
            raise SimulationError("MuJoCo warned during the sweep; the results are not trustworthy")
        case, step = np.argwhere(bad)[0]
        raise SimulationError(
            f"case {case} ({scenarios[case].name}) went unstable in MuJoCo at t = "
            f"{expected[step] - timestep_s:.6g} s; reduce the timestep or check k and c"
        )

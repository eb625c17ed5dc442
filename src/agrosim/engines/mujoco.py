"""MuJoCo engine: ``models/agrorobot.xml`` stepped with its actuators fed the IK command.

The drive actuators receive θ_cmd (position actuators) and θ̇_cmd (velocity actuators, for the
``relative`` damper reading) from the path's inverse kinematics. MuJoCo holds a control constant
over a step, so each step's control is the command at the middle of the step: this makes the
step's impulse second-order accurate in the step (a command taken at the start of the step lags
by half a step, which costs ~1 mm of error at variant III's speeds).

All steps run in one ``mujoco.rollout`` call with precomputed controls; P is read from the
``framepos`` sensor of site ``P``.
"""

from __future__ import annotations

import copy
import functools
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np
from mujoco import rollout

from agrosim.command import DriveCommand, half_step_command
from agrosim.compensation import effective_drive
from agrosim.drives import configure_mujoco
from agrosim.engines.grid import DEFAULT_SAMPLE_PERIOD_S, sample_times, steps_per_sample
from agrosim.errors import SimulationError
from agrosim.model import ArmParameters, load_mujoco, model_path, parameters_from_model
from agrosim.result import SimulationResult, drive_settings
from agrosim.scenario import Scenario

Integrator = Literal["RK4", "implicitfast", "Euler", "implicit"]
DEFAULT_INTEGRATOR: Integrator = "RK4"
DEFAULT_TIMESTEP_S = 2.5e-4
"""Default step [s]: with RK4 the max |Δp| then agrees with the analytic engine to < 2 µm."""

ControlTiming = Literal["midpoint", "start"]


def prepare_model(
    scenario: Scenario,
    path: str | Path | None = None,
    timestep_s: float = DEFAULT_TIMESTEP_S,
    integrator: Integrator = DEFAULT_INTEGRATOR,
    payload_kg: float = 0.0,
) -> mujoco.MjModel:
    """Compile the arm and set its drives, integrator, step and payload for ``scenario``.

    The file is compiled once per path and copied for each case (compiling costs milliseconds,
    copying microseconds), so sweeps over thousands of models stay cheap.
    """
    m, arm = _compiled(str(Path(path) if path is not None else model_path()))
    m = copy.copy(m)
    if payload_kg:
        apply_payload(m, arm, payload_kg)
    k, c = effective_drive(scenario, arm)
    configure_mujoco(m, k, c, scenario.damping)
    m.opt.timestep = timestep_s
    m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    return m


@functools.lru_cache(maxsize=8)
def _compiled(path: str) -> tuple[mujoco.MjModel, ArmParameters]:
    m = load_mujoco(path)
    return m, parameters_from_model(m, path)


def apply_payload(m: mujoco.MjModel, arm: ArmParameters, mass_kg: float) -> None:
    """Merge a point mass at P into link 3 of ``m`` in place.

    The numbers come from :meth:`ArmParameters.with_payload`: one formula for every engine.
    """
    heavy = arm.with_payload(mass_kg)
    b = m.jnt_bodyid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "joint3")]
    m.body_mass[b] = heavy.m3
    m.body_ipos[b, 0] = heavy.r3
    m.body_inertia[b, 1] = heavy.J_Z3  # local y: the joint axis
    m.body_inertia[b, 2] = heavy.J_Y3  # local z: perpendicular, in the arm's plane
    mujoco.mj_setConst(m, mujoco.MjData(m))  # derived constants (subtree masses, ...)


def initial_state(
    m: mujoco.MjModel,
    scenario: Scenario,
    q_cmd0: np.ndarray,
    ctrl0: np.ndarray,
    d: mujoco.MjData | None = None,
) -> np.ndarray:
    """MuJoCo's full physics state at rest at t = 0: static equilibrium or undeflected.

    ``d`` is scratch data of a model with ``m``'s sizes, to reuse across calls.
    """
    d = d if d is not None else mujoco.MjData(m)
    q0 = static_equilibrium_mujoco(m, q_cmd0, d) if scenario.initial == "equilibrium" else q_cmd0
    d.qpos[:] = q0
    d.qvel[:] = 0
    d.ctrl[:] = ctrl0
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state0, spec)
    return state0


def step_controls(
    scenario: Scenario,
    arm: ArmParameters,
    timestep_s: float,
    nstep: int,
    control_timing: ControlTiming = "midpoint",
) -> np.ndarray:
    """Controls (nstep, 6) for the six drive actuators: θ_cmd and θ̇_cmd held over each step."""
    if control_timing == "midpoint":
        q, qd = half_step_command(scenario, arm, timestep_s, nstep)
        return np.concatenate([q[1::2], qd[1::2]], axis=-1)
    q, qd = DriveCommand(scenario, arm).sample(timestep_s * np.arange(nstep))
    return np.concatenate([q, qd], axis=-1)


def static_equilibrium_mujoco(
    m: mujoco.MjModel, q_cmd: np.ndarray, d: mujoco.MjData | None = None
) -> np.ndarray:
    """Link angles at rest with the springs commanded to ``q_cmd`` [rad], from MuJoCo's gravity.

    Fixed-point iteration θ ← θ_cmd − G(θ)/k with G from MuJoCo's recursive Newton–Euler at zero
    velocity and acceleration; it contracts by |∂G/∂θ|/k ≈ 4e-3 per iteration for this arm.
    """
    d = d if d is not None else mujoco.MjData(m)
    kp = m.actuator_gainprm[:3, 0].copy()
    q = np.array(q_cmd, dtype=float)
    g = np.empty(m.nv)
    for _ in range(100):
        d.qpos[:] = q
        d.qvel[:] = 0
        mujoco.mj_kinematics(m, d)  # frames
        mujoco.mj_comPos(m, d)  # centres of mass and motion axes, which mj_rne needs
        mujoco.mj_rne(m, d, 0, g)  # flg_acc = 0 and q̇ = 0: the gravity torque alone
        q_new = q_cmd - g / kp
        if np.max(np.abs(q_new - q)) < 1e-15:
            return q_new
        q = q_new
    return q


def simulate_mujoco(
    scenario: Scenario,
    path: str | Path | None = None,
    timestep_s: float = DEFAULT_TIMESTEP_S,
    integrator: Integrator = DEFAULT_INTEGRATOR,
    sample_period_s: float = DEFAULT_SAMPLE_PERIOD_S,
    control_timing: ControlTiming = "midpoint",
    payload_kg: float = 0.0,
) -> SimulationResult:
    """Simulate ``scenario`` in MuJoCo.

    Args:
        scenario: What to simulate.
        path: MJCF file of the arm (default ``models/agrorobot.xml``).
        timestep_s: Integration step [s].
        integrator: MuJoCo integrator name.
        sample_period_s: Output spacing [s], a multiple of the step.
        control_timing: ``midpoint`` (default) or ``start`` of each step for the held command.
        payload_kg: Point mass at P [kg], merged into link 3.

    Returns:
        The sampled time series.
    """
    m = prepare_model(scenario, path, timestep_s, integrator, payload_kg)
    arm = _compiled(str(Path(path) if path is not None else model_path()))[1]  # no payload
    scenario.check(arm)
    stride = steps_per_sample(sample_period_s, timestep_s)
    t_out = sample_times(scenario.end_time_s, sample_period_s)
    # One step more than the samples need: the framepos sensor reads P before each step, so the
    # last sample's P comes from the extra step's sensor reading.
    nstep = (t_out.size - 1) * stride + 1
    control = step_controls(scenario, arm, timestep_s, nstep, control_timing)[None]
    p_cmd = scenario.path.evaluate(t_out)[0]
    drive = DriveCommand(scenario, arm)
    q_cmd, _ = drive.sample(t_out)
    state0 = initial_state(m, scenario, drive.at_rest(), control[0, 0])
    q0 = state0[1:4].copy()
    d = mujoco.MjData(m)
    state, sensordata = _quiet_rollout(m, d, state0, control)
    _check_warnings(d, state, timestep_s)
    # FULLPHYSICS state: [time, qpos (3), qvel (3), ...]; state[0, i] is after step i, while
    # sensordata[0, i] is P at the start of step i (time i·dt).
    q = np.vstack([q0, state[0, stride - 1 : nstep - 1 : stride, 1:4]])
    p = sensordata[0, ::stride, :3]
    settings = {
        "integrator": integrator,
        "timestep_s": timestep_s,
        "sample_period_s": sample_period_s,
        "control_timing": control_timing,
        **drive_settings(scenario, arm, payload_kg),
        "mujoco_version": mujoco.__version__,
    }
    return SimulationResult("mujoco", scenario, t_out, p_cmd, p, q_cmd, q, settings)


def _quiet_rollout(
    m: mujoco.MjModel, d: mujoco.MjData, state0: np.ndarray, control: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``rollout`` with MuJoCo's own warning text kept off the terminal.

    MuJoCo prints a multi-line warning when a simulation goes unstable; agrosim reports it as one
    line of its own instead (:func:`_check_warnings`), from the counters in ``d.warning``.
    """
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda _msg: None)
    try:
        return rollout.rollout(m, d, state0[None], control)
    finally:
        mujoco.set_mju_user_warning(previous)


def _check_warnings(d: mujoco.MjData, state: np.ndarray, timestep_s: float) -> None:
    """Raise on any MuJoCo warning or a non-finite state, naming when it happened."""
    expected = timestep_s * np.arange(1, state.shape[1] + 1)
    # On an unstable step MuJoCo resets the data, so its clock jumps back: the first such step.
    jumped = np.flatnonzero(np.abs(state[0, :, 0] - expected) > 0.5 * timestep_s)
    when = f" at t = {expected[jumped[0]] - timestep_s:.6g} s" if jumped.size else ""
    for i in range(mujoco.mjtWarning.mjNWARNING):
        if d.warning[i].number > 0:
            name = mujoco.mjtWarning(i).name
            cause = (
                "the simulation went unstable: the step is too large for the drives' stiffness "
                "and damping; reduce --timestep"
                if name == "mjWARN_BADQACC"
                else "the simulation is not trustworthy"
            )
            raise SimulationError(f"MuJoCo warned {name}{when}: {cause}")
    if not np.all(np.isfinite(state)):
        bad = int(np.argmax(~np.isfinite(state[0]).all(axis=-1)))
        raise SimulationError(
            f"the simulation diverged (non-finite state) at t = "
            f"{state[0, bad, 0]:.6g} s; reduce the timestep or check k and c"
        )

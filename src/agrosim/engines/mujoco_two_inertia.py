"""The two-inertia drive in MuJoCo, built from ``agrorobot.xml`` by an ``MjSpec`` edit.

Every element of the drive is one of MuJoCo's own (MuJoCo XML reference):

* a **rotor hinge** ``rotor_i`` per joint, on its own body, whose ``armature`` carries B
  (joint/armature: the inertia "due to a rotor spinning faster than the joint itself due to a
  geared transmission", i.e. N² J_rotor);
* a **fixed tendon** ``transmission_i`` with coefficients (rotor_i: +1, joint_i: −1), so that its
  length is θ − q, with ``stiffness`` k, ``damping`` c_t and ``springlength`` 0: its passive force
  −k(θ − q) − c_t(θ̇ − q̇) acts as −τ_s on the rotor and +τ_s on the link;
* the link joint's ``damping`` c_b;
* a **position actuator** ``motor_i`` on the rotor hinge with kp = K_p, kv = K_d — force
  kp·ctrl − kp·θ − kv·θ̇ — ``forcelimited`` with ``forcerange`` ±τ_max. MuJoCo clamps the
  actuator's whole force, its kv part included (the tests check it). With the setpoint
  u = θ_cmd + (K_d θ̇_cmd + τ_ff)/K_p the force is K_p(θ_cmd − θ) + K_d(θ̇_cmd − θ̇) + τ_ff,
  clipped: exactly the drive's law (:func:`setpoint`).

The paper's actuators ``spring_i``/``damper_i`` and the keyframe (sized for them) are removed.

Rotor bodies. MuJoCo needs a moving body to have mass and inertia, so each rotor body has
:data:`ROTOR_BODY_MASS_KG` and :data:`ROTOR_BODY_INERTIA_KGM2` on its axis and the armature is
B minus that inertia: the rotor's inertia about its axis is B exactly. They hang on the world
body, so the joint-space inertia is block-diagonal, diag(M(q), B) — Spong's reduced model, with
no coupling — and gravity exerts no torque on a rotor.

Controls between steps. Each motor keeps a control history of :data:`HISTORY_SAMPLES` samples
(MuJoCo 4's ``nsample``/``interp``/``delay``) read with ``interp = cubic`` and a delay of
:data:`HISTORY_DELAY_STEPS` steps: fed the setpoint at t_n + 3h at step n, every RK4 stage then
sees a Catmull–Rom cubic through the setpoint's exact node values, at the stage's own time. A
setpoint held over each step instead errs by O(h²) amplified by the stiff motor loop (28 µm on
variant III at 0.25 ms, against 0.028 µm read through the history; measured). With the delay
set to 0 the history is not read and the held control acts.

Structure is compiled once per model file; drive values, step and delay are set on copies.
"""

from __future__ import annotations

import copy
import functools
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from agrosim.errors import DriveError
from agrosim.model import JOINTS
from agrosim.model.files import resolve
from agrosim.physics.two_inertia import TwoInertiaDrive

Array = NDArray[np.float64]

ROTORS = ("rotor1", "rotor2", "rotor3")
TENDONS = ("transmission1", "transmission2", "transmission3")
MOTORS = ("motor1", "motor2", "motor3")
MOTOR_FORCE_SENSORS = ("motor1_force", "motor2_force", "motor3_force")
PAPER_ACTUATORS = ("spring1", "spring2", "spring3", "damper1", "damper2", "damper3")

ROTOR_BODY_MASS_KG = 1e-6
"""Mass of each rotor body [kg] (MuJoCo needs > 0); it sits on the rotor's axis."""
ROTOR_BODY_INERTIA_KGM2 = 1e-9
"""Principal inertias of each rotor body [kg·m²]; subtracted from the armature (total = B)."""
HISTORY_SAMPLES = 4
"""Samples of each motor's control history: the cubic read needs the two nodes around the
stage and one on either side."""
HISTORY_DELAY_STEPS = 3
"""The history is read this many steps late, so that a stage's four nodes are all recorded."""


def two_inertia_spec(model_file: str | Path) -> mujoco.MjSpec:
    """The arm's spec with two-inertia drives (values set later by :func:`configure`)."""
    spec = mujoco.MjSpec.from_file(str(model_file))
    for name in PAPER_ACTUATORS:
        act = spec.actuator(name)
        if act is not None:
            spec.delete(act)
    for key in list(spec.keys):
        spec.delete(key)
    for i, joint_name in enumerate(JOINTS):
        joint = spec.joint(joint_name)
        carrier = joint.parent.parent
        pos = np.asarray(joint.parent.pos, dtype=float) + np.asarray(joint.pos, dtype=float)
        body = spec.worldbody.add_body(name=f"{ROTORS[i]}_body", pos=_world(spec, carrier, pos))
        body.explicitinertial = True
        body.mass = ROTOR_BODY_MASS_KG
        body.ipos = [0.0, 0.0, 0.0]
        body.inertia = [ROTOR_BODY_INERTIA_KGM2] * 3
        body.add_joint(
            name=ROTORS[i],
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=np.asarray(joint.axis, dtype=float),
            armature=1.0,
            damping=[0.0, 0.0, 0.0],
        )
        tendon = spec.add_tendon(
            name=TENDONS[i], stiffness=[1.0, 0.0, 0.0], damping=[0.0, 0.0, 0.0], springlength=[0, 0]
        )
        tendon.wrap_joint(ROTORS[i], 1.0)
        tendon.wrap_joint(joint_name, -1.0)
        act = spec.add_actuator(name=MOTORS[i], target=ROTORS[i], trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=1.0, kv=0.0)
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-1.0, 1.0]
        act.nsample = HISTORY_SAMPLES
        act.interp = 2  # cubic (Catmull–Rom)
        act.delay = 0.0
        spec.add_sensor(
            name=MOTOR_FORCE_SENSORS[i],
            type=mujoco.mjtSensor.mjSENS_ACTUATORFRC,
            objtype=mujoco.mjtObj.mjOBJ_ACTUATOR,
            objname=MOTORS[i],
        )
    return spec


def _world(spec: mujoco.MjSpec, body: mujoco.MjsBody, pos: Array) -> list[float]:
    """World position of ``pos`` in ``body``'s frame with all joints at 0 (frames unrotated)."""
    out = np.array(pos, dtype=float)
    while body is not None and body.name != spec.worldbody.name:
        if not np.allclose(body.quat, [1, 0, 0, 0]):
            raise DriveError(f"body {body.name!r} is rotated; the rotor placement assumes not")
        out = out + np.asarray(body.pos, dtype=float)
        body = body.parent
    return out.tolist()


@functools.lru_cache(maxsize=8)
def _compiled(path: str, stamp: tuple[int, int]) -> mujoco.MjModel:
    return two_inertia_spec(path).compile()


def compiled(model_file: str | Path) -> mujoco.MjModel:
    """The two-inertia model of ``model_file``, compiled once per file version; do not edit."""
    p = resolve(model_file)
    st = p.stat()
    return _compiled(str(p.resolve()), (st.st_mtime_ns, st.st_size))


def addresses(m: mujoco.MjModel) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """(qpos addresses, dof addresses) of joint1..3 then rotor1..3, each (6,)."""
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in (*JOINTS, *ROTORS)]
    return np.array([m.jnt_qposadr[j] for j in ids]), np.array([m.jnt_dofadr[j] for j in ids])


def configure(m: mujoco.MjModel, drive: TwoInertiaDrive, cubic: bool) -> None:
    """Set the drive's values on a copy of :func:`compiled` in place (module doc).

    Args:
        m: The model (its ``opt.timestep`` already set).
        drive: The drive.
        cubic: Read the motors' setpoints from the control history (else the held control).

    Raises:
        DriveError: B is too small for the rotor body's own inertia.
    """
    if np.any(drive.B <= 2 * ROTOR_BODY_INERTIA_KGM2):
        raise DriveError(
            f"rotor inertia {list(drive.rotor_inertia_kgm2)} kg·m² is too small for the MuJoCo "
            f"model; it must exceed {2 * ROTOR_BODY_INERTIA_KGM2:g} kg·m²"
        )
    _, dof = addresses(m)
    for i in range(3):
        m.dof_armature[dof[3 + i]] = drive.B[i] - ROTOR_BODY_INERTIA_KGM2
        m.dof_damping[dof[i]] = drive.c_b[i]
        t = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, TENDONS[i])
        m.tendon_stiffness[t] = drive.k[i]
        m.tendon_damping[t] = drive.c_t[i]
        a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, MOTORS[i])
        # Position actuator: force = kp·ctrl − kp·θ − kv·θ̇ (gainprm[0], biasprm[1], biasprm[2]).
        m.actuator_gainprm[a, 0] = drive.kp[i]
        m.actuator_biasprm[a, 1] = -drive.kp[i]
        m.actuator_biasprm[a, 2] = -drive.kd[i]
        m.actuator_forcerange[a] = (-drive.tau_max[i], drive.tau_max[i])
        m.actuator_delay[a] = HISTORY_DELAY_STEPS * m.opt.timestep if cubic else 0.0
    mujoco.mj_setConst(m, mujoco.MjData(m))


def prepare(model_file: str | Path, drive: TwoInertiaDrive, timestep_s: float, cubic: bool):
    """A configured copy of the two-inertia model (:func:`compiled` then :func:`configure`)."""
    m = copy.copy(compiled(model_file))
    m.opt.timestep = timestep_s
    configure(m, drive, cubic)
    return m


def setpoint(drive: TwoInertiaDrive, values: Array) -> Array:
    """Position-actuator control u = θ_cmd + (K_d θ̇_cmd + τ_ff)/K_p from the command (..., 9).

    kp(u − θ) − kv θ̇ then equals K_p(θ_cmd − θ) + K_d(θ̇_cmd − θ̇) + τ_ff.
    """
    v = np.asarray(values, dtype=float)
    return v[..., 0:3] + (drive.kd * v[..., 3:6] + v[..., 6:9]) / drive.kp


def initial_state(
    m: mujoco.MjModel,
    q0: Array,
    theta0: Array,
    ctrl0: Array,
    history: Array | None,
    d: mujoco.MjData | None = None,
) -> Array:
    """MuJoCo's full physics state at rest: link angles ``q0``, motor angles ``theta0``.

    ``history`` (4, 3) are the motors' history values at t = −4h … −h (the cubic read), or
    ``None`` for held controls.
    """
    d = d if d is not None else mujoco.MjData(m)
    mujoco.mj_resetData(m, d)
    qadr, _ = addresses(m)
    d.qpos[qadr[:3]] = q0
    d.qpos[qadr[3:]] = theta0
    d.qvel[:] = 0
    d.ctrl[:] = ctrl0
    if history is not None:
        times = m.opt.timestep * np.arange(-HISTORY_SAMPLES, 0, dtype=float)
        for i in range(3):
            a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, MOTORS[i])
            mujoco.mj_initCtrlHistory(m, d, a, times, np.ascontiguousarray(history[:, i]))
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state0, spec)
    return state0

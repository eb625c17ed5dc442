"""The compliant drives: one Kelvin–Voigt element per joint, between command and link.

The paper puts a spring k and a damper c in every drive. Two readings of the damper exist:

* ``relative``: τ = k(θ_cmd − θ) + c(θ̇_cmd − θ̇) — spring and damper in parallel between the
  drive's commanded angle and the link, the textbook Kelvin–Voigt element.
* ``absolute`` (default): τ = k(θ_cmd − θ) − c θ̇ — the damper between link and ground. The
  reproduction study finds that only this reading lets the error grow with speed as the paper's
  published maxima do, so it is the default.

In MuJoCo both are realised with the model's own elements: the position actuator ``spring_i``
(kp = k) fed θ_cmd, and for ``relative`` the velocity actuator ``damper_i`` (kv = c) fed θ̇_cmd,
for ``absolute`` the joint's ``damping`` = c with the velocity actuator switched off.
"""

from __future__ import annotations

from typing import Literal

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim.model import DAMPERS, JOINTS, SPRINGS

DampingReading = Literal["relative", "absolute"]
DAMPING_READINGS: tuple[DampingReading, ...] = ("relative", "absolute")
DEFAULT_DAMPING: DampingReading = "absolute"
"""The reading that comes closest to the paper's published maxima (``agrosim reproduce``)."""


def drive_torque(
    q: ArrayLike,
    qd: ArrayLike,
    q_cmd: ArrayLike,
    qd_cmd: ArrayLike,
    stiffness: ArrayLike,
    damping: ArrayLike,
    reading: DampingReading,
) -> NDArray[np.float64]:
    """Torque of the Kelvin–Voigt drives, (..., 3) in [N·m].

    Args:
        q: Link angles (..., 3) [rad].
        qd: Link velocities (..., 3) [rad/s].
        q_cmd: Commanded angles (..., 3) [rad].
        qd_cmd: Commanded rates (..., 3) [rad/s] (unused for ``absolute``).
        stiffness: k per joint [N·m/rad].
        damping: c per joint [N·m·s/rad].
        reading: ``relative`` or ``absolute`` (see module doc).
    """
    k, c = np.asarray(stiffness, dtype=float), np.asarray(damping, dtype=float)
    q, qd, q_cmd = np.asarray(q), np.asarray(qd), np.asarray(q_cmd)
    spring = k * (q_cmd - q)
    if reading == "relative":
        return spring + c * (np.asarray(qd_cmd) - qd)
    if reading == "absolute":
        return spring - c * qd
    raise ValueError(f"damping reading {reading!r} is unknown; use one of {DAMPING_READINGS}")


def configure_mujoco(
    m: mujoco.MjModel, stiffness: ArrayLike, damping: ArrayLike, reading: DampingReading
) -> None:
    """Set the drives of an agrorobot ``MjModel`` in place to k, c and the damping reading.

    Args:
        m: Model compiled from ``agrorobot.xml`` (edited in place).
        stiffness: k per joint [N·m/rad].
        damping: c per joint [N·m·s/rad].
        reading: ``relative`` (velocity actuator kv = c, no joint damping) or ``absolute``
            (joint damping = c, velocity actuator gain 0).
    """
    if reading not in DAMPING_READINGS:
        raise ValueError(f"damping reading {reading!r} is unknown; use one of {DAMPING_READINGS}")
    k = np.broadcast_to(np.asarray(stiffness, dtype=float), (3,))
    c = np.broadcast_to(np.asarray(damping, dtype=float), (3,))
    for i, (s, d, j) in enumerate(zip(SPRINGS, DAMPERS, JOINTS, strict=True)):
        a_s = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, s)
        a_d = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, d)
        dof = m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]
        # Position actuator: force = kp·ctrl − kp·q (gainprm[0] = kp, biasprm[1] = −kp).
        m.actuator_gainprm[a_s, 0] = k[i]
        m.actuator_biasprm[a_s, 1] = -k[i]
        kv = c[i] if reading == "relative" else 0.0
        # Velocity actuator: force = kv·ctrl − kv·q̇ (gainprm[0] = kv, biasprm[2] = −kv).
        m.actuator_gainprm[a_d, 0] = kv
        m.actuator_biasprm[a_d, 2] = -kv
        m.dof_damping[dof] = c[i] if reading == "absolute" else 0.0

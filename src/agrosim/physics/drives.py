"""The paper's compliant drives: one Kelvin–Voigt element per joint, between command and link.

The paper puts a spring k and a damper c in every drive. Two readings of the damper exist
(:data:`agrosim.choices.DAMPER`):

* ``relative``: τ = k(θ_cmd − θ) + c(θ̇_cmd − θ̇) — spring and damper in parallel between the
  drive's commanded angle and the link, the textbook Kelvin–Voigt element.
* ``absolute`` (default): τ = k(θ_cmd − θ) − c θ̇ — the damper between link and ground. The
  reproduction study finds that only this reading lets the error grow with speed as the paper's
  published maxima do, so it is the default.

In MuJoCo both are realised with the model's own elements: the position actuator ``spring_i``
(kp = k) fed θ_cmd, and for ``relative`` the velocity actuator ``damper_i`` (kv = c) fed θ̇_cmd,
for ``absolute`` the joint's ``damping`` = c with the velocity actuator switched off.

Every drive model follows :class:`Drive`; a plan carries one (:class:`PaperDrive` here, or
:class:`~agrosim.physics.two_inertia.TwoInertiaDrive`), and each engine realises it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim.choices import DAMPER, DamperReading
from agrosim.model import DAMPERS, JOINTS, SPRINGS, ArmParameters

if TYPE_CHECKING:  # imported where used: a plan of the paper's drive needs no MuJoCo
    import mujoco

Array = NDArray[np.float64]
Triple = tuple[float, float, float]


@runtime_checkable
class Drive(Protocol):
    """What a plan carries of a drive model, and what the engines, reports and checks ask of it."""

    @property
    def model(self) -> str:
        """The model's name, a value of :data:`agrosim.choices.DRIVE`."""
        ...

    @property
    def stiffness_nm_per_rad(self) -> Triple:
        """Drive (transmission) stiffness k per joint [N·m/rad]."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """Every parameter, units in the keys (for a result's settings and ``summary.json``)."""
        ...

    def describe(self) -> str:
        """One line for output headers."""
        ...

    def linearisation(self, arm: ArmParameters, q_cmd: ArrayLike) -> tuple[Array, Array, Array]:
        """(M, C, K) of the arm with this drive linearised at rest under the held command.

        M δẍ + C δẋ + K δx = 0 in the drive's coordinates (the links' δq; for a two-inertia drive
        (δq, δθ)), for the step-size and modal checks of the engines
        (:func:`agrosim.physics.modes.quadratic_modes` gives the modes).
        """
        ...


@dataclass(frozen=True)
class PaperDrive:
    """The paper's drive as an engine simulates it: k and c per joint and the damper reading."""

    stiffness_nm_per_rad: Triple
    """k per joint [N·m/rad] (for ``feedback``, the equivalent stiffer drive's)."""
    damping_nms_per_rad: Triple
    """c per joint [N·m·s/rad]."""
    damper: DamperReading
    """``absolute`` or ``relative`` (module doc)."""

    model = "paper"
    """The drive model's name."""

    def __post_init__(self) -> None:
        DAMPER.check(self.damper)

    @property
    def k(self) -> Array:
        """Stiffness k (3,) [N·m/rad]."""
        return np.array(self.stiffness_nm_per_rad)

    @property
    def c(self) -> Array:
        """Damping c (3,) [N·m·s/rad]."""
        return np.array(self.damping_nms_per_rad)

    def to_dict(self) -> dict[str, Any]:  # noqa: D102
        return {
            "model": self.model,
            "stiffness_nm_per_rad": list(self.stiffness_nm_per_rad),
            "damping_nms_per_rad": list(self.damping_nms_per_rad),
            "damper": self.damper,
        }

    def describe(self) -> str:  # noqa: D102
        return (
            f"paper drive: k {self.stiffness_nm_per_rad[0]:.6g} N·m/rad, c "
            f"{self.damping_nms_per_rad[0]:.6g} N·m·s/rad, damper {self.damper}"
        )

    def linearisation(  # noqa: D102
        self, arm: ArmParameters, q_cmd: ArrayLike
    ) -> tuple[Array, Array, Array]:
        from agrosim.physics.modes import paper_drive_matrices

        _, M, C, K = paper_drive_matrices(arm, q_cmd, self.k, self.c, self.damper)
        return M, C, K


def drive_torque(
    q: ArrayLike,
    qd: ArrayLike,
    q_cmd: ArrayLike,
    qd_cmd: ArrayLike,
    stiffness: ArrayLike,
    damping: ArrayLike,
    damper: DamperReading,
) -> NDArray[np.float64]:
    """Torque of the Kelvin–Voigt drives, (..., 3) in [N·m].

    Args:
        q: Link angles (..., 3) [rad].
        qd: Link velocities (..., 3) [rad/s].
        q_cmd: Commanded angles (..., 3) [rad].
        qd_cmd: Commanded rates (..., 3) [rad/s] (unused for ``absolute``).
        stiffness: k per joint [N·m/rad].
        damping: c per joint [N·m·s/rad].
        damper: ``relative`` or ``absolute`` (see module doc).
    """
    k, c = np.asarray(stiffness, dtype=float), np.asarray(damping, dtype=float)
    q, qd, q_cmd = np.asarray(q), np.asarray(qd), np.asarray(q_cmd)
    spring = k * (q_cmd - q)
    if damper == "relative":
        return spring + c * (np.asarray(qd_cmd) - qd)
    if damper == "absolute":
        return spring - c * qd
    DAMPER.check(damper)
    raise AssertionError(damper)  # unreachable: check() raised


def configure_mujoco(
    m: mujoco.MjModel, stiffness: ArrayLike, damping: ArrayLike, damper: DamperReading
) -> None:
    """Set the drives of an agrorobot ``MjModel`` in place to k, c and the damper reading.

    Args:
        m: Model compiled from ``agrorobot.xml`` (edited in place).
        stiffness: k per joint [N·m/rad].
        damping: c per joint [N·m·s/rad].
        damper: ``relative`` (velocity actuator kv = c, no joint damping) or ``absolute``
            (joint damping = c, velocity actuator gain 0).
    """
    import mujoco

    DAMPER.check(damper)
    k = np.broadcast_to(np.asarray(stiffness, dtype=float), (3,))
    c = np.broadcast_to(np.asarray(damping, dtype=float), (3,))
    for i, (s, d, j) in enumerate(zip(SPRINGS, DAMPERS, JOINTS, strict=True)):
        a_s = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, s)
        a_d = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, d)
        dof = m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]
        # Position actuator: force = kp·ctrl − kp·q (gainprm[0] = kp, biasprm[1] = −kp).
        m.actuator_gainprm[a_s, 0] = k[i]
        m.actuator_biasprm[a_s, 1] = -k[i]
        kv = c[i] if damper == "relative" else 0.0
        # Velocity actuator: force = kv·ctrl − kv·q̇ (gainprm[0] = kv, biasprm[2] = −kv).
        m.actuator_gainprm[a_d, 0] = kv
        m.actuator_biasprm[a_d, 2] = -kv
        m.dof_damping[dof] = c[i] if damper == "absolute" else 0.0

"""The arm's parameters, read from the model file ``agrorobot.xml``: the one source of truth.

The analytic model, the drives and every engine take their geometry, masses, inertias, drive
stiffness and damping from :func:`load_parameters`, which reads the compiled MuJoCo model. The
file's structure (three hinges, axes, inertia frames) is checked here, so that a file that no
longer matches the paper's chain fails loudly instead of giving silently wrong numbers.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from agrosim.errors import ModelError
from agrosim.model.files import compiled, resolve

if TYPE_CHECKING:
    import mujoco

JOINTS = ("joint1", "joint2", "joint3")
SPRINGS = ("spring1", "spring2", "spring3")
DAMPERS = ("damper1", "damper2", "damper3")
SITE_P = "P"


@dataclass(frozen=True)
class ArmParameters:
    """Geometry, inertia and drive parameters of the RRR arm (paper's notation).

    Links 2 and 3 are described in their own frame: x along the link, y along the joint axis,
    z perpendicular to the link in the arm's vertical plane.
    """

    lambda1: float
    """Height of joint 2 above the base, λ1 [m]."""
    l2: float
    """Length of link 2 [m]."""
    l3: float
    """Length of link 3, joint 3 to P [m]."""
    m2: float
    """Mass of link 2 [kg]."""
    m3: float
    """Mass of link 3 [kg]."""
    r2: float
    """Distance from joint 2 to link 2's centre of mass, along the link [m] (paper: l2/2)."""
    r3: float
    """Distance from joint 3 to link 3's centre of mass, along the link [m] (paper: l3/2)."""
    J_Y1: float
    """Inertia of link 1 about the vertical axis [kg·m²]."""
    J_X2: float
    """Inertia of link 2 about its own axis [kg·m²] (paper: 0; the file: a tiny positive value)."""
    J_Y2: float
    """Inertia of link 2 about the perpendicular in the arm's plane [kg·m²]."""
    J_Z2: float
    """Inertia of link 2 about the joint axis [kg·m²]."""
    J_X3: float
    """Inertia of link 3 about its own axis [kg·m²]."""
    J_Y3: float
    """Inertia of link 3 about the perpendicular in the arm's plane [kg·m²]."""
    J_Z3: float
    """Inertia of link 3 about the joint axis [kg·m²]."""
    g: float
    """Gravitational acceleration, pointing down [m/s²]."""
    stiffness_nm_per_rad: tuple[float, float, float]
    """Drive stiffness k per joint [N·m/rad]."""
    damping_nms_per_rad: tuple[float, float, float]
    """Drive damping coefficient c per joint [N·m·s/rad]."""

    def with_payload(self, mass_kg: float) -> ArmParameters:
        """Copy with a point mass ``mass_kg`` [kg] at P, merged into link 3.

        The merged link keeps its axial inertia; its centre of mass moves to
        r3' = (m3 r3 + m_p l3) / (m3 + m_p) and its transverse inertias gain the parallel-axis
        terms m3 (r3' − r3)² + m_p (l3 − r3')².
        """
        if not (np.isfinite(mass_kg) and mass_kg >= 0):
            raise ModelError(f"payload = {mass_kg!r} kg is not allowed; it must be finite and >= 0")
        m = self.m3 + mass_kg
        r = (self.m3 * self.r3 + mass_kg * self.l3) / m
        shift = self.m3 * (r - self.r3) ** 2 + mass_kg * (self.l3 - r) ** 2
        return replace(self, m3=m, r3=r, J_Y3=self.J_Y3 + shift, J_Z3=self.J_Z3 + shift)

    def geometry(self) -> ArmParameters:
        """Copy with only λ1, l2, l3 kept and the rest set to 0.

        It keys the caches that need kinematics alone, so that arms differing only in inertia
        or drives share their entries.
        """
        inertial = (
            "m2",
            "m3",
            "r2",
            "r3",
            "J_Y1",
            "J_X2",
            "J_Y2",
            "J_Z2",
            "J_X3",
            "J_Y3",
            "J_Z3",
            "g",
        )
        return replace(
            self,
            **dict.fromkeys(inertial, 0.0),
            stiffness_nm_per_rad=(0.0,) * 3,
            damping_nms_per_rad=(0.0,) * 3,
        )

    def with_axial_inertia(self, value: float) -> ArmParameters:
        """Copy with J_X2 = J_X3 = ``value`` [kg·m²] (0 gives the paper's exact model)."""
        return replace(self, J_X2=value, J_X3=value)


def _check(condition: bool | np.bool_, path: str, what: str) -> None:
    if not condition:
        raise ModelError(f"model file {path!r}: {what}")


def parameters_from_model(m: mujoco.MjModel, source: str = "<model>") -> ArmParameters:
    """Read :class:`ArmParameters` from a compiled model, checking it is the paper's chain.

    Raises:
        ModelError: a joint, actuator or site is missing, or the chain's axes, frames or inertia
            layout differ from what the analytic model assumes.
    """
    import mujoco

    ids = {}
    for name, kind in (
        [(j, mujoco.mjtObj.mjOBJ_JOINT) for j in JOINTS]
        + [(a, mujoco.mjtObj.mjOBJ_ACTUATOR) for a in SPRINGS + DAMPERS]
        + [(SITE_P, mujoco.mjtObj.mjOBJ_SITE)]
    ):
        ids[name] = mujoco.mj_name2id(m, kind, name)
        _check(ids[name] >= 0, source, f"has no {kind.name[6:].lower()} named {name!r}")
    _check(m.nq == 3 and m.nv == 3, source, f"has nq={m.nq}, nv={m.nv}; the arm has 3 hinges")
    axes = [np.array(m.jnt_axis[ids[j]]) for j in JOINTS]
    _check(np.allclose(axes[0], [0, 0, 1]), source, "joint1 axis must be 0 0 1 (vertical)")
    for j, ax in zip(JOINTS[1:], axes[1:], strict=True):
        _check(np.allclose(ax, [0, -1, 0]), source, f"{j} axis must be 0 -1 0")
    bodies = [int(m.jnt_bodyid[ids[j]]) for j in JOINTS]
    b1, b2, b3 = bodies
    _check(
        int(m.body_parentid[b3]) == b2 and int(m.body_parentid[b2]) == b1,
        source,
        "joints must be on a serial chain link1 -> link2 -> link3",
    )
    for b in bodies:
        _check(
            np.allclose(m.body_quat[b], [1, 0, 0, 0])
            and np.allclose(m.body_iquat[b], [1, 0, 0, 0]),
            source,
            "body and inertia frames must be aligned with the parent",
        )
        _check(np.allclose(m.jnt_pos[m.body_jntadr[b]], 0), source, "joints sit at body origins")
    _check(np.allclose(m.body_pos[b1], 0), source, "link1 must sit at the base origin")
    _check(np.allclose(m.body_pos[b2][:2], 0), source, "link2 must sit on the vertical axis")
    _check(np.allclose(m.body_pos[b3][1:], 0), source, "link3 must sit on link2's x axis")
    site = ids[SITE_P]
    _check(
        int(m.site_bodyid[site]) == b3 and np.allclose(m.site_pos[site][1:], 0),
        source,
        "site P must lie on link3's x axis",
    )
    for b in (b2, b3):
        _check(np.allclose(m.body_ipos[b][1:], 0), source, "centres of mass lie on the link axes")
    _check(
        np.allclose(m.opt.gravity[:2], 0) and m.opt.gravity[2] < 0,
        source,
        "gravity must point along -z",
    )
    _check(
        np.all(m.dof_armature == 0) and np.all(m.dof_frictionloss == 0),
        source,
        "joints must have no armature and no friction loss (the paper's model has neither)",
    )
    _check(
        np.all(m.jnt_stiffness == 0),
        source,
        "joint stiffness must be 0; the drive spring is the position actuator's kp",
    )
    k, c = [], []
    for s, d, j in zip(SPRINGS, DAMPERS, JOINTS, strict=True):
        a_s, a_d = ids[s], ids[d]
        _check(
            int(m.actuator_trnid[a_s, 0]) == ids[j] and int(m.actuator_trnid[a_d, 0]) == ids[j],
            source,
            f"{s} and {d} must act on {j}",
        )
        kp = float(m.actuator_gainprm[a_s, 0])
        _check(
            np.isclose(m.actuator_biasprm[a_s, 1], -kp) and kp > 0,
            source,
            f"{s} must be a position actuator with kp > 0",
        )
        kv = float(m.actuator_gainprm[a_d, 0])
        _check(
            np.isclose(m.actuator_biasprm[a_d, 2], -kv) and kv >= 0,
            source,
            f"{d} must be a velocity actuator with kv >= 0",
        )
        k.append(kp)
        c.append(kv + float(m.dof_damping[m.jnt_dofadr[ids[j]]]))
    I1, I2, I3 = (np.array(m.body_inertia[b]) for b in bodies)
    return ArmParameters(
        lambda1=float(m.body_pos[b2][2]),
        l2=float(m.body_pos[b3][0]),
        l3=float(m.site_pos[site][0]),
        m2=float(m.body_mass[b2]),
        m3=float(m.body_mass[b3]),
        r2=float(m.body_ipos[b2][0]),
        r3=float(m.body_ipos[b3][0]),
        J_Y1=float(I1[2]),
        J_X2=float(I2[0]),
        J_Y2=float(I2[2]),
        J_Z2=float(I2[1]),
        J_X3=float(I3[0]),
        J_Y3=float(I3[2]),
        J_Z3=float(I3[1]),
        g=float(-m.opt.gravity[2]),
        stiffness_nm_per_rad=(k[0], k[1], k[2]),
        damping_nms_per_rad=(c[0], c[1], c[2]),
    )


def load_parameters(path: str | Path | None = None) -> ArmParameters:
    """Read the arm's parameters from an MJCF file (default the shipped model), once per file."""
    p = resolve(path)
    st = p.stat()
    return _parameters(str(p.resolve()), (st.st_mtime_ns, st.st_size), str(p))


@functools.lru_cache(maxsize=16)
def _parameters(path: str, stamp: tuple[int, int], shown: str) -> ArmParameters:
    return parameters_from_model(compiled(path), shown)

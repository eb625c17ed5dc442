"""The two-inertia drive: an elastic joint with rotor inertia, a motor position loop and a clip.

Per joint i, Spong's reduced elastic-joint model (M. W. Spong, "Modeling and control of elastic
joint robots", ASME J. Dyn. Syst. Meas. Control 109(4):310–319, 1987; A. De Luca, W. Book,
"Robots with flexible elements", Springer Handbook of Robotics, 2008, §13.1.1) with viscous
transmission and bearing terms:

    M(q) q̈ + h(q, q̇) + G(q) = τ_s − c_b q̇                           (link)
    B θ̈ = τ_m − τ_s                                                    (rotor, link side)
    τ_s = k (θ − q) + c_t (θ̇ − q̇)                                     (transmission)
    τ_m = clip(K_p (θ_cmd − θ) + K_d (θ̇_cmd − θ̇) + τ_ff, ±τ_max)       (motor loop, §13.1.3)

q is the link angle (the paper's θ), θ the motor angle divided by the gear ratio N, B = N² J_rotor.
The reduced model keeps only the rotor's own spin in its kinetic energy, so B is a diagonal
inertia on θ and link and rotor couple through τ_s alone. M, h, G are
:mod:`agrosim.physics.dynamics`' derived equations.

The paper's drive is the limit B → 0, K_p → ∞ (:func:`paper_limit_drive`): the motor angle then
is the command, and τ_s is the paper's Kelvin–Voigt element — with c_t = 0, c_b = c the
``absolute`` reading, with c_t = c, c_b = 0 the ``relative`` one.

Link-side feedback (the ``feedback`` compensation) adds −γ(K_p q + K_d q̇) to the unclipped motor
torque: the motor command corrected by the measured link-angle error, θ_cmd = θ_ff + γ(q_r − q).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim.choices import DamperReading
from agrosim.errors import DriveError
from agrosim.model import ArmParameters
from agrosim.physics.dynamics import terms

Array = NDArray[np.float64]
Triple = tuple[float, float, float]
PerJoint = float | Sequence[float]
"""A parameter as given: one value for all joints, or three values."""

MODEL = "two-inertia"
"""The drive file's ``model`` value for this drive (:data:`agrosim.choices.DRIVE`)."""
STATE_SIZE = 12
"""Length of the state y = (q, θ, q̇, θ̇)."""
UNREACHABLE = 1e12
"""Torque [N·m] and speed [rad/s] limit that stands for "no limit" (fields must be finite)."""

_RULES: dict[str, tuple[str, bool]] = {
    "rotor_inertia_kgm2": ("kg·m²", True),
    "stiffness_nm_per_rad": ("N·m/rad", True),
    "transmission_damping_nms_per_rad": ("N·m·s/rad", False),
    "bearing_damping_nms_per_rad": ("N·m·s/rad", False),
    "motor_kp_nm_per_rad": ("N·m/rad", True),
    "motor_kd_nms_per_rad": ("N·m·s/rad", False),
    "torque_limit_nm": ("N·m", True),
    "speed_limit_rad_per_s": ("rad/s", True),
}
"""Field → (unit, strictly positive). B, k, K_p, τ_max and the speed limit must be > 0 (without
them the rotor has no equation, the arm no rest state); the dampings and K_d may be 0."""
DRIVE_KEYS: tuple[str, ...] = tuple(_RULES)
"""The parameter keys of a drive file's ``[drive]`` table, besides ``model``."""


def _triple(name: str, value: Any) -> Triple:
    unit, positive = _RULES[name]
    items = list(value) if isinstance(value, (list, tuple, np.ndarray)) else [value] * 3
    wrong = f"drive {name} = {value!r} must be a number or a list of 3 numbers in {unit}"
    if len(items) != 3:
        raise DriveError(wrong)
    out = []
    for x in items:
        if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.number)):
            raise DriveError(wrong)
        x = float(x)
        if not math.isfinite(x) or (x <= 0 if positive else x < 0):
            raise DriveError(
                f"drive {name} = {value!r} {unit} is not allowed; each value must be finite and "
                + ("> 0" if positive else ">= 0")
            )
        out.append(x)
    return (out[0], out[1], out[2])


@dataclass(frozen=True, init=False)
class TwoInertiaDrive:
    """The three two-inertia drives, link-side units, one value per joint (module doc).

    Every field accepts one value for all joints or three values, stored as a validated 3-tuple.
    """

    rotor_inertia_kgm2: Triple
    """B = N² J_rotor, rotor inertia reflected to the link side [kg·m²]."""
    stiffness_nm_per_rad: Triple
    """k, torsional stiffness of the transmission [N·m/rad]."""
    transmission_damping_nms_per_rad: Triple
    """c_t, damping in parallel with k, on θ̇ − q̇ [N·m·s/rad]."""
    bearing_damping_nms_per_rad: Triple
    """c_b, viscous friction of the link bearing, on q̇ [N·m·s/rad]."""
    motor_kp_nm_per_rad: Triple
    """K_p, proportional gain of the motor position loop, link side [N·m/rad]."""
    motor_kd_nms_per_rad: Triple
    """K_d, derivative gain of the motor position loop, link side [N·m·s/rad]."""
    torque_limit_nm: Triple
    """τ_max, peak motor torque at the link side (the clip) [N·m]."""
    speed_limit_rad_per_s: Triple
    """Largest motor speed |θ̇| at the link side [rad/s]; checked in reports, not enforced."""

    def __init__(
        self,
        rotor_inertia_kgm2: PerJoint,
        stiffness_nm_per_rad: PerJoint,
        transmission_damping_nms_per_rad: PerJoint,
        bearing_damping_nms_per_rad: PerJoint,
        motor_kp_nm_per_rad: PerJoint,
        motor_kd_nms_per_rad: PerJoint,
        torque_limit_nm: PerJoint,
        speed_limit_rad_per_s: PerJoint,
    ) -> None:
        """Validate and store each parameter as a 3-tuple.

        Raises:
            DriveError: a value is not a number or three numbers, not finite, or out of range.
        """
        given = locals()
        for f in fields(self):
            object.__setattr__(self, f.name, _triple(f.name, given[f.name]))

    model = MODEL
    """The drive model's name."""

    @property
    def B(self) -> Array:  # noqa: N802 -- the symbol of the equations
        """Rotor inertia B (3,) [kg·m²]."""
        return np.array(self.rotor_inertia_kgm2)

    @property
    def k(self) -> Array:
        """Transmission stiffness k (3,) [N·m/rad]."""
        return np.array(self.stiffness_nm_per_rad)

    @property
    def c_t(self) -> Array:
        """Transmission damping c_t (3,) [N·m·s/rad]."""
        return np.array(self.transmission_damping_nms_per_rad)

    @property
    def c_b(self) -> Array:
        """Bearing damping c_b (3,) [N·m·s/rad]."""
        return np.array(self.bearing_damping_nms_per_rad)

    @property
    def kp(self) -> Array:
        """Motor proportional gain K_p (3,) [N·m/rad]."""
        return np.array(self.motor_kp_nm_per_rad)

    @property
    def kd(self) -> Array:
        """Motor derivative gain K_d (3,) [N·m·s/rad]."""
        return np.array(self.motor_kd_nms_per_rad)

    @property
    def tau_max(self) -> Array:
        """Torque limit τ_max (3,) [N·m]."""
        return np.array(self.torque_limit_nm)

    @property
    def speed_max(self) -> Array:
        """Motor speed limit (3,) [rad/s]."""
        return np.array(self.speed_limit_rad_per_s)

    @property
    def fastest_rotor_rate_per_s(self) -> float:
        """The largest |λ| of B λ² + (K_d + c_t) λ + (K_p + k) = 0 over the joints [1/s].

        The rotor's own modes with its link held: for stiff motor loops (B → 0, K_p → ∞) the
        fastest of the linearised arm. An estimate, per joint and without the links: the coupled
        arm's fastest mode is a little faster (the preset at variant III's start: 185/s against
        172/s); the engines choose their step on the coupled one (:attr:`agrosim.plan.Plan.modes`).
        """
        B, C, K = self.B, self.kd + self.c_t, self.kp + self.k
        disc = C * C - 4 * B * K
        rate = np.where(disc >= 0, (C + np.sqrt(np.abs(disc))) / (2 * B), np.sqrt(K / B))
        return float(np.max(rate))

    def with_values(self, **changes: PerJoint) -> TwoInertiaDrive:
        """A copy with some parameters replaced (validated like the constructor)."""
        return replace(self, **changes)  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, Any]:
        """The ``[drive]`` table of a drive file: ``model`` and every key as 3 floats."""
        return {"model": MODEL, **{f.name: list(getattr(self, f.name)) for f in fields(self)}}

    def describe(self) -> str:
        """One line for output headers."""
        return (
            f"two-inertia drive: B {_fmt(self.rotor_inertia_kgm2)} kg·m², k "
            f"{_fmt(self.stiffness_nm_per_rad)} N·m/rad, motor loop K_p "
            f"{_fmt(self.motor_kp_nm_per_rad)} N·m/rad, τ_max {_fmt(self.torque_limit_nm)} N·m"
        )

    def linearisation(
        self, arm: ArmParameters, q_cmd: ArrayLike, feedback_gain: float = 0.0
    ) -> tuple[Array, Array, Array]:
        """(M6, C6, K6) of the arm and drives linearised at rest, in (δq, δθ), command held.

        :func:`agrosim.physics.modes.two_inertia_matrices` (beside the paper drive's
        :func:`~agrosim.physics.modes.paper_drive_matrices`) at the rest of ``q_cmd`` [rad], with
        link-side feedback of gain ``feedback_gain`` [1].
        """
        from agrosim.physics.modes import two_inertia_matrices  # it imports this module

        values = (self.B, self.k, self.c_t, self.c_b, self.kp, self.kd, feedback_gain)
        _, _, M, C, K = two_inertia_matrices(arm, q_cmd, *values)
        return M, C, K


def _fmt(values: Triple) -> str:
    return "/".join(f"{x:.6g}" for x in values) if len(set(values)) > 1 else f"{values[0]:.6g}"


def split_state(y: ArrayLike) -> tuple[Array, Array, Array, Array]:
    """(q [rad], θ [rad], q̇ [rad/s], θ̇ [rad/s]) of states y (..., 12)."""
    y = np.asarray(y, dtype=float)
    return y[..., 0:3], y[..., 3:6], y[..., 6:9], y[..., 9:12]


def transmission_torque(
    drive: TwoInertiaDrive, q: ArrayLike, theta: ArrayLike, qd: ArrayLike, thetad: ArrayLike
) -> Array:
    """τ_s = k (θ − q) + c_t (θ̇ − q̇), (..., 3) [N·m]: the torque the gear passes to the link."""
    q, theta = np.asarray(q, dtype=float), np.asarray(theta, dtype=float)
    return drive.k * (theta - q) + drive.c_t * (np.asarray(thetad) - np.asarray(qd))


def unclipped_motor_torque(
    drive: TwoInertiaDrive,
    y: ArrayLike,
    command: ArrayLike,
    feedback_gain: float = 0.0,
) -> Array:
    """The unclipped motor torque u = K_p (θ_cmd − θ − γq) + K_d (θ̇_cmd − θ̇ − γq̇) + τ_ff [N·m].

    Args:
        drive: The drive.
        y: States (..., 12).
        command: (θ_cmd, θ̇_cmd, τ_ff) stacked, (..., 9) [rad, rad/s, N·m].
        feedback_gain: γ of link-side feedback (0 without it) [1].
    """
    q, theta, qd, thetad = split_state(y)
    c = np.asarray(command, dtype=float)
    g = feedback_gain
    return (
        drive.kp * (c[..., 0:3] - theta - g * q)
        + drive.kd * (c[..., 3:6] - thetad - g * qd)
        + c[..., 6:9]
    )


def motor_torque(drive: TwoInertiaDrive, u: ArrayLike, mode: ArrayLike | None = None) -> Array:
    """τ_m from the unclipped torque u (..., 3) [N·m].

    Args:
        drive: The drive (τ_max is used).
        u: Unclipped torque [N·m].
        mode: ``None``: clip(u, ±τ_max). Else per joint 0 (τ_m = u) or ±1 (τ_m = ±τ_max): the clip
            frozen, for integrators that locate the switches themselves.
    """
    u = np.asarray(u, dtype=float)
    if mode is None:
        return np.clip(u, -drive.tau_max, drive.tau_max)
    mode = np.asarray(mode)
    return np.where(mode == 0, u, mode * drive.tau_max)


def clip_mode(drive: TwoInertiaDrive, u: ArrayLike) -> NDArray[np.int64]:
    """The clip mode u implies: 0 within ±τ_max, else its sign (..., 3)."""
    u = np.asarray(u, dtype=float)
    return np.where(u > drive.tau_max, 1, np.where(u < -drive.tau_max, -1, 0))


def rhs(
    arm: ArmParameters,
    drive: TwoInertiaDrive,
    y: ArrayLike,
    command: ArrayLike,
    feedback_gain: float = 0.0,
    mode: ArrayLike | None = None,
) -> Array:
    """ẏ of one state y (12,) given the command (9,) at that time (module doc).

    Returns:
        (q̇, θ̇, q̈, θ̈), (12,) in [rad/s, rad/s, rad/s², rad/s²].
    """
    q, theta, qd, thetad = split_state(y)
    tau_s = transmission_torque(drive, q, theta, qd, thetad)
    tau_m = motor_torque(drive, unclipped_motor_torque(drive, y, command, feedback_gain), mode)
    M, h, G = terms(arm, q, qd)
    qdd = np.linalg.solve(M, tau_s - drive.c_b * qd - h - G)
    return np.concatenate([qd, thetad, qdd, (tau_m - tau_s) / drive.B])


def paper_limit_drive(
    arm: ArmParameters,
    reading: DamperReading,
    scale: float,
    rotor_inertia0_kgm2: float,
    motor_kp0_nm_per_rad: float,
    damping_ratio: float = 1.0,
) -> TwoInertiaDrive:
    """The two-inertia drive that tends to the paper's as ``scale`` grows (module doc).

    Schedule s ≥ 1: K_p = s K_p0, B = B0 / s and K_d = 2ζ√(K_p B) — a motor loop of fixed damping
    ratio ζ (so K_d is constant) whose natural frequency √(K_p/B) grows like s. With θ_cmd the IK
    reference, B θ̈ = K_p(θ_cmd − θ) + K_d(θ̇_cmd − θ̇) − τ_s forces θ = θ_cmd − (τ_s + B θ̈)/K_p plus
    transients on the loop's time scale √(B/K_p), so θ → θ_cmd and τ_s → the paper's drive; the
    leading deviation is the series compliance 1/K_p (the singular-perturbation view of Spong 1987,
    De Luca & Book 2008 §13.1.4). k and c are the arm file's (the paper's); limits out of reach.

    Args:
        arm: Arm parameters (their k and c are the paper's).
        reading: ``absolute`` (c_t = 0, c_b = c) or ``relative`` (c_t = c, c_b = 0).
        scale: s ≥ 1 [1].
        rotor_inertia0_kgm2: B0 at s = 1 [kg·m²].
        motor_kp0_nm_per_rad: K_p0 at s = 1 [N·m/rad].
        damping_ratio: ζ of the motor loop on the rotor alone [1].
    """
    if not (math.isfinite(scale) and scale >= 1):
        raise DriveError(f"limit scale = {scale!r} must be finite and >= 1")
    kp = motor_kp0_nm_per_rad * scale
    B = rotor_inertia0_kgm2 / scale
    c, zero = arm.damping_nms_per_rad, (0.0, 0.0, 0.0)
    return TwoInertiaDrive(
        rotor_inertia_kgm2=B,
        stiffness_nm_per_rad=arm.stiffness_nm_per_rad,
        transmission_damping_nms_per_rad=c if reading == "relative" else zero,
        bearing_damping_nms_per_rad=zero if reading == "relative" else c,
        motor_kp_nm_per_rad=kp,
        motor_kd_nms_per_rad=2 * damping_ratio * math.sqrt(kp * B),
        torque_limit_nm=UNREACHABLE,
        speed_limit_rad_per_s=UNREACHABLE,
    )

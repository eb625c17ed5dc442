"""Where along a segment an input shaper is designed, and shaping a reference motion.

The rule: the impulses (:mod:`agrosim.control.shaping`) are designed on the linearised modes
(:mod:`agrosim.physics.modes`) of the controller's model at one pose of the segment, held — by
default the segment's **end pose**, where the arm rings after braking and where its lowest mode
is lowest along Table 1's path (``shaper_pose``: ``end``, ``mid-braking`` or ``start``). The
shaper convolves the path's time law (:class:`~agrosim.scenario.path.ShapedProfile`), so P stays
on the commanded line, the motion lasts the shaper's delay longer, and every compensation's drive
command follows the shaped motion (shaping combines with the feedforward). A shaper whose
impulses vary with the pose along the motion is not offered.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike

from agrosim.choices import (
    DEFAULT_SHAPER_POSE,
    EI_VTOL,
    SHAPER,
    SHAPER_POSE,
    ShaperName,
    ShaperPose,
)
from agrosim.control.compensation import effective_drive
from agrosim.control.shaping import Shaper, design_shaper
from agrosim.model import ArmParameters
from agrosim.physics.modes import Mode, paper_drive_modes, two_inertia_modes
from agrosim.physics.two_inertia import TwoInertiaDrive
from agrosim.scenario import Scenario
from agrosim.scenario.path import Reference
from agrosim.scenario.segments import ReferenceMotion


def schedule_time_s(reference: ReferenceMotion, pose: ShaperPose = DEFAULT_SHAPER_POSE) -> float:
    """When along ``reference`` the pose ``pose`` is reached [s].

    ``end``: T; ``start``: 0; ``mid-braking``: halfway between the start of braking (the last
    breakpoint but one) and T.
    """
    SHAPER_POSE.check(pose)
    T = reference.duration_s
    if pose == "end":
        return T
    if pose == "start":
        return 0.0
    b = reference.breakpoints_s
    braking = b[-2] if len(b) >= 2 else 0.0
    return 0.5 * (braking + T)


def schedule_modes(
    reference: ReferenceMotion,
    arm: ArmParameters,
    stiffness: ArrayLike,
    damping: ArrayLike,
    pose: ShaperPose = DEFAULT_SHAPER_POSE,
) -> tuple[Mode, ...]:
    """The paper drive's modes at rest at the reference's pose ``pose`` (held there).

    The held command is the IK reference at :func:`schedule_time_s`; a compensation's command
    differs from it by the drive deflection (mrad), which moves the modes by ~1e-4 relative.
    """
    t = schedule_time_s(reference, pose)
    q_cmd = reference.at(arm, np.array([t]))[1][0]
    return paper_drive_modes(arm, q_cmd, stiffness, damping)


def shape_reference(
    reference: Reference,
    arm: ArmParameters,
    stiffness: ArrayLike,
    damping: ArrayLike,
    kind: ShaperName,
    pose: ShaperPose = DEFAULT_SHAPER_POSE,
    modes: Sequence[Mode] | None = None,
    v_tol: float = EI_VTOL,
) -> tuple[Reference, Shaper]:
    """Shape a reference (path and IK branch) for an arm and drive: the planner's entry point.

    The shaper ``kind`` is designed on ``modes`` if given (e.g. a two-inertia drive's,
    :func:`agrosim.physics.modes.two_inertia_modes`), else on the paper drive's modes at the
    reference's ``pose`` (:func:`schedule_modes`; the segment's end by default). The reference's
    time law is convolved with the impulses (:meth:`Reference.shaped`): the shaped motion runs on
    the same line and lasts ``shaper.delay_s`` longer.

    Args:
        reference: The motion to shape.
        arm: The arm the shaper is designed for (the controller's model).
        stiffness: Drive stiffness k per joint [N·m/rad].
        damping: Drive damping c per joint [N·m·s/rad].
        kind: A shaper of :data:`agrosim.choices.SHAPER` other than ``none``.
        pose: Which pose's modes (``end``, ``mid-braking``, ``start``).
        modes: Modes to design on instead of the paper drive's at ``pose``.
        v_tol: V_tol of an EI shaper [1].

    Returns:
        (the shaped reference, the shaper).
    """
    if modes is None:
        modes = schedule_modes(reference, arm, stiffness, damping, pose)
    shaper = design_shaper(kind, modes, v_tol)
    return reference.shaped(shaper.amplitudes, shaper.times_s), shaper


MASS_FIELDS = ("m2", "m3", "J_Y1", "J_X2", "J_Y2", "J_Z2", "J_X3", "J_Y3", "J_Z3")
"""The arm's mass and inertia parameters, scaled together by ``controller_mass_scale`` (as
:func:`agrosim.control.compensation.controller_model` scales every link of the Pinocchio model)."""


def controller_arm(arm: ArmParameters, mass_scale: float) -> ArmParameters:
    """The controller's arm: ``arm`` with every link mass and inertia times ``mass_scale``."""
    if mass_scale == 1.0:
        return arm
    return replace(arm, **{f: mass_scale * getattr(arm, f) for f in MASS_FIELDS})


def two_inertia_schedule_modes(
    reference: ReferenceMotion,
    arm: ArmParameters,
    drive: TwoInertiaDrive,
    pose: ShaperPose = DEFAULT_SHAPER_POSE,
    feedback_gain: float = 0.0,
) -> tuple[Mode, ...]:
    """A two-inertia drive's modes (links and motors) at rest at the reference's pose ``pose``.

    As :func:`schedule_modes`, with :func:`agrosim.physics.modes.two_inertia_modes` and the
    link-side feedback gain ``feedback_gain`` [1].
    """
    t = schedule_time_s(reference, pose)
    q_cmd = reference.at(arm, np.array([t]))[1][0]
    d = drive
    return two_inertia_modes(
        arm, (1 + feedback_gain) * q_cmd, d.B, d.k, d.c_t, d.c_b, d.kp, d.kd, feedback_gain
    )


def scenario_shaping(scenario: Scenario, nominal: ArmParameters) -> tuple[Reference, Shaper | None]:
    """The scenario's reference, shaped if it names a shaper; and its shaper (or ``None``).

    The shaper is designed on the controller's model: the nominal arm (no payload) with its mass
    scale, and the drive the engines simulate (:func:`~agrosim.control.compensation.
    effective_drive`, k(1 + γ) under ``feedback``) with the controller's stiffness scale. A
    controller stiffness error (1 + δ)² thus designs the shaper for a frequency ≈ (1 + δ) times
    the true one (exactly so but for gravity's share of K, ∂G/∂q, ~0.5 % of the drives' k).
    With a two-inertia drive it is designed on that drive's modes, links and motors together
    (:func:`two_inertia_schedule_modes`; its transmission stiffness scaled likewise, link-side
    feedback γ under ``feedback``).
    """
    reference = scenario.motion
    if scenario.shaper == SHAPER.default:
        return reference, None
    arm = controller_arm(nominal, float(scenario.controller_mass_scale))
    two = scenario.two_inertia_plant
    modes = None
    if two is not None:
        from agrosim.control.motor import link_feedback_gain

        scale = float(scenario.controller_stiffness_scale)
        known = two.with_values(stiffness_nm_per_rad=tuple(two.k * scale))
        modes = two_inertia_schedule_modes(
            reference, arm, known, scenario.shaper_pose, link_feedback_gain(scenario)
        )
    k, c = effective_drive(scenario, nominal)
    return shape_reference(
        reference,
        arm,
        k * scenario.controller_stiffness_scale,
        c,
        scenario.shaper,
        scenario.shaper_pose,
        modes,
    )

"""A plan: one scenario checked and turned, once, into everything an engine integrates.

scenario → :func:`build_plan` → :class:`Plan` → engine → result. The plan holds the arm as the
model file describes it (what the controller knows), the plant (the same arm with the scenario's
payload), the reference motion (the scenario's path and IK branch, its time law input-shaped if
the scenario names a shaper, :mod:`agrosim.control.schedule`; or a motion given to it, such as a
pick cycle's segments), the drive the engines simulate (a :class:`~agrosim.physics.drives.Drive`:
the paper's :class:`~agrosim.physics.drives.PaperDrive` or a
:class:`~agrosim.physics.two_inertia.TwoInertiaDrive`), the drive command along that reference,
and the state at rest at t = 0. Engines read a plan; they never call back into the checks, the
kinematics or the control layer.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from agrosim.choices import SHAPER
from agrosim.control.command import DriveCommand, build_command, command_bytes
from agrosim.control.compensation import effective_drive
from agrosim.control.motor import link_feedback_gain
from agrosim.model import ArmParameters, load_parameters
from agrosim.model.files import resolve
from agrosim.physics.drives import Drive, PaperDrive
from agrosim.physics.equilibrium import static_equilibrium, two_inertia_equilibrium
from agrosim.physics.two_inertia import TwoInertiaDrive
from agrosim.plan.path_modes import PathModes, motion_modes, path_modes
from agrosim.scenario import LinePath, Scenario
from agrosim.scenario.budget import check_memory
from agrosim.scenario.path import Reference
from agrosim.scenario.segments import ReferenceMotion

if TYPE_CHECKING:
    from agrosim.control.shaping import Shaper

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Outline:
    """What a plan is made of before its command is built (:func:`outline`).

    Enough to choose a step and to estimate a run's cost.
    """

    scenario: Scenario
    """What is simulated."""
    reference: ReferenceMotion
    """The commanded motion: the scenario's line and IK branch, its time law shaped if the
    scenario names a shaper; or a motion given to :func:`build_plan` (a pick cycle's
    :class:`~agrosim.scenario.segments.PiecewiseReference`)."""
    model_file: Path
    """The arm's MJCF file."""
    nominal: ArmParameters
    """The arm as the model file describes it: what any command shaping knows."""
    arm: ArmParameters
    """The plant: the nominal arm with the scenario's payload merged into link 3."""
    drive: Drive
    """The drive the engines simulate (the paper's ``feedback``: its equivalent stiffer drive)."""

    @property
    def two_inertia(self) -> TwoInertiaDrive | None:
        """The drive if it is a two-inertia drive, else ``None``."""
        return self.drive if isinstance(self.drive, TwoInertiaDrive) else None

    @property
    def stiffness_nm_per_rad(self) -> Array:
        """Drive (transmission) stiffness the engines simulate per joint [N·m/rad]."""
        return np.array(self.drive.stiffness_nm_per_rad)

    @property
    def damping_nms_per_rad(self) -> Array:
        """The paper drive's damping c, or a two-inertia drive's transmission c_t [N·m·s/rad]."""
        d = self.drive
        if isinstance(d, TwoInertiaDrive):
            return d.c_t
        return np.array(d.damping_nms_per_rad)  # type: ignore[attr-defined]

    @property
    def path(self) -> LinePath:
        """The commanded straight line and its speed profile (a line reference's only)."""
        if not isinstance(self.reference, Reference):
            raise TypeError("this plan's reference is not one straight line")
        return self.reference.path

    @property
    def duration_s(self) -> float:
        """Motion time [s]: the path's T, plus the shaper's delay when shaped."""
        return self.reference.duration_s

    @property
    def end_time_s(self) -> float:
        """End of the simulated interval, T + tail [s]."""
        return self.duration_s + self.scenario.tail_s

    @functools.cached_property
    def modes(self) -> PathModes:
        """The plant's fastest linearised mode and its static deflection along the motion.

        What the engines choose or check their step against (:mod:`agrosim.plan.path_modes`):
        along the line for a line reference, else at poses sampled along the motion; for a
        two-inertia drive, the 6-DOF linearisation of links and motors, link-side feedback
        included.
        """
        k, c = self.stiffness_nm_per_rad, self.damping_nms_per_rad
        k3, c3 = (k[0], k[1], k[2]), (c[0], c[1], c[2])
        drive = self.two_inertia
        gamma = link_feedback_gain(self.scenario) if drive is not None else 0.0
        damper = self.scenario.damper
        if not isinstance(self.reference, Reference):
            return motion_modes(self.arm, k3, c3, self.reference, damper, drive, gamma)
        path = self.path
        return path_modes(
            self.arm, k3, c3, path.start_m, path.end_m, self.reference.branch, damper, drive, gamma
        )


@dataclass(frozen=True, eq=False)
class Plan(Outline):
    """Everything an engine needs to simulate one scenario."""

    command: DriveCommand
    """θ_cmd(t), θ̇_cmd(t) (and a two-inertia drive's τ_ff(t))."""
    q0: Array = field(repr=False)
    """Link angles at rest at t = 0 [rad]: static equilibrium, or the command (undeflected)."""
    motor0: Array | None = field(default=None, repr=False)
    """A two-inertia drive's motor angles at rest at t = 0 [rad] (``None`` for the paper's)."""
    shaper: Shaper | None = None
    """The input shaper of the reference's time law (``None``: unshaped)."""

    @property
    def state0(self) -> Array:
        """The full rest state: (q, q̇) = (q0, 0), or (q, θ, q̇, θ̇) for a two-inertia drive."""
        if self.motor0 is None:
            return np.concatenate([self.q0, np.zeros(3)])
        return np.concatenate([self.q0, self.motor0, np.zeros(6)])

    def p_cmd(self, t: Array) -> Array:
        """The commanded point P at times ``t`` [s], ``t.shape + (3,)`` [m]."""
        return self.reference.p_cmd(t)

    def drive_settings(self) -> dict[str, Any]:
        """The plant's drive, the compensation and the payload, for a result's settings."""
        if self.two_inertia is None:
            k, c = self.scenario.drive_parameters(self.nominal)
        else:
            k, c = self.two_inertia.k, self.two_inertia.c_t
        out = {
            "stiffness_nm_per_rad": k.tolist(),
            "damping_nms_per_rad": c.tolist(),
            "drive": self.drive.to_dict(),
            "compensation": self.scenario.compensation,
            "payload_kg": self.scenario.payload_kg,
        }
        if self.shaper is not None:
            out["shaper"] = {
                "name": self.scenario.shaper,
                "pose": self.scenario.shaper_pose,
                "amplitudes": list(self.shaper.amplitudes),
                "times_s": list(self.shaper.times_s),
                "delay_s": self.shaper.delay_s,
            }
        return out


def outline(
    scenario: Scenario, model: str | Path | None = None, reference: ReferenceMotion | None = None
) -> Outline:
    """``scenario`` checked against the arm of ``model``, its plant, drive and reference resolved.

    With ``reference``, as in :func:`build_plan`.

    Raises:
        ScenarioError: the scenario's shaper cannot be designed (no oscillating mode).
        WorkspaceError: IK cannot follow the path.
        ModelError: the model file is missing or malformed.
    """
    return _outline(scenario, model, reference)[0]


def _outline(
    scenario: Scenario, model: str | Path | None, reference: ReferenceMotion | None
) -> tuple[Outline, Shaper | None]:
    model_file = resolve(model)
    nominal = load_parameters(model_file)
    if reference is None:
        scenario.check(nominal)
    arm = nominal.with_payload(scenario.payload_kg) if scenario.payload_kg else nominal
    drive = plant_drive(scenario, nominal)
    shaper: Shaper | None = None
    if reference is not None:
        pass  # a given motion is followed as it is
    elif scenario.shaper == SHAPER.default:  # as scenario_shaping, without importing the
        reference = scenario.motion  # shapers (and scipy.optimize) for an unshaped run
    else:
        from agrosim.control.schedule import scenario_shaping

        reference, shaper = scenario_shaping(scenario, nominal)
    return Outline(scenario, reference, model_file, nominal, arm, drive), shaper


def build_plan(
    scenario: Scenario, model: str | Path | None = None, reference: ReferenceMotion | None = None
) -> Plan:
    """Check ``scenario`` against the arm of ``model`` and build its plan.

    With ``reference`` the plan follows that motion instead of the scenario's line (which is then
    neither checked nor shaped: whoever built the motion checked it); the scenario gives the
    drive, the compensation, the payload, the initial state and the tail.

    Raises:
        ScenarioError: the scenario's shaper cannot be designed (no oscillating mode).
        WorkspaceError: IK cannot follow the path.
        ModelError: the model file is missing or malformed.
        DriveError: a two-inertia drive's torque limit cannot hold the arm at rest, or its
            feedforward cannot be bounded on the reference.
        SimulationError: the arm cannot be held at rest (static equilibrium fails).
        LimitError: building the command would need more memory than the limit
            (:mod:`agrosim.scenario.budget`).
    """
    duration = None if reference is None else reference.duration_s
    check_memory(command_bytes(scenario, duration), f"the drive command of {scenario.name}")
    o, shaper = _outline(scenario, model, reference)
    drive, ref = o.drive, o.reference
    command = build_command(scenario, o.nominal, str(o.model_file.resolve()), drive, ref)
    rest = command.values_at_rest()
    undeflected = scenario.initial == "undeflected"
    motor0: Array | None = None
    if isinstance(drive, TwoInertiaDrive):
        if undeflected:  # link and motor on the reference, the springs relaxed
            q0 = ref.at(o.nominal, np.zeros(1))[1][0]
            motor0 = q0
        else:
            eq = two_inertia_equilibrium(
                o.arm, drive, rest[0:3], rest[6:9], command.link_feedback_gain
            )
            q0, motor0 = eq.q, eq.theta
    else:
        q_cmd = rest[0:3]
        q0 = q_cmd if undeflected else static_equilibrium(o.arm, q_cmd, o.stiffness_nm_per_rad)
    return Plan(scenario, ref, o.model_file, o.nominal, o.arm, drive, command, q0, motor0, shaper)


def plant_drive(scenario: Scenario, nominal: ArmParameters) -> Drive:
    """The drive the engines simulate for ``scenario`` on the arm ``nominal``.

    The paper's: k and c of the scenario or the model file (the ``feedback`` compensation's
    equivalent stiffer drive, :func:`~agrosim.control.compensation.effective_drive`). A
    two-inertia drive: the scenario's, its k and c_t overridden by the scenario's stiffness and
    damping values when given.
    """
    two = scenario.two_inertia_plant
    if two is not None:
        return two
    k, c = effective_drive(scenario, nominal)
    return PaperDrive(_triple(k), _triple(c), scenario.damper)


def _triple(a: Array) -> tuple[float, float, float]:
    return (float(a[0]), float(a[1]), float(a[2]))


def as_plan(case: Scenario | Plan, model: str | Path | None = None) -> Plan:
    """``case`` if it is a plan, else its plan on ``model``."""
    return case if isinstance(case, Plan) else build_plan(case, model)


def as_outline(case: Scenario | Outline, model: str | Path | None = None) -> Outline:
    """``case`` if it is an outline (or a plan), else its outline on ``model``."""
    return case if isinstance(case, Outline) else outline(case, model)

"""A plan: one scenario checked and turned, once, into everything an engine integrates.

scenario → :func:`build_plan` → :class:`Plan` → engine → result. The plan holds the arm as the
model file describes it (what the controller knows), the plant (the same arm with the scenario's
payload), the drive the engines simulate (a :class:`~agrosim.physics.drives.Drive`: the paper's
:class:`~agrosim.physics.drives.PaperDrive` or a
:class:`~agrosim.physics.two_inertia.TwoInertiaDrive`), the drive command, and the state at rest
at t = 0. Engines read a plan; they never call back into the checks, the kinematics or the
control layer.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agrosim.control.command import DriveCommand, build_command
from agrosim.control.compensation import effective_drive
from agrosim.model import ArmParameters, load_parameters
from agrosim.model.files import resolve
from agrosim.physics.drives import Drive, PaperDrive
from agrosim.physics.equilibrium import static_equilibrium, two_inertia_equilibrium
from agrosim.physics.two_inertia import TwoInertiaDrive
from agrosim.scenario import LinePath, Scenario
from agrosim.scenario.path import Reference

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Plan:
    """Everything an engine needs to simulate one scenario."""

    scenario: Scenario
    """What is simulated."""
    reference: Reference
    """The commanded motion (the scenario's own line and timing unless a compensation
    reshapes its timing)."""
    model_file: Path
    """The arm's MJCF file."""
    nominal: ArmParameters
    """The arm as the model file describes it: what any command shaping knows."""
    arm: ArmParameters
    """The plant: the nominal arm with the scenario's payload merged into link 3."""
    drive: Drive
    """The drive the engines simulate (the paper's ``feedback``: its equivalent stiffer drive)."""
    command: DriveCommand
    """θ_cmd(t), θ̇_cmd(t) (and a two-inertia drive's τ_ff(t))."""
    q0: Array = field(repr=False)
    """Link angles at rest at t = 0 [rad]: static equilibrium, or the command (undeflected)."""
    motor0: Array | None = field(default=None, repr=False)
    """A two-inertia drive's motor angles at rest at t = 0 [rad] (``None`` for the paper's)."""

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
    def state0(self) -> Array:
        """The full rest state: (q, q̇) = (q0, 0), or (q, θ, q̇, θ̇) for a two-inertia drive."""
        if self.motor0 is None:
            return np.concatenate([self.q0, np.zeros(3)])
        return np.concatenate([self.q0, self.motor0, np.zeros(6)])

    @property
    def path(self) -> LinePath:
        """The commanded straight line and its speed profile."""
        return self.reference.path

    @property
    def duration_s(self) -> float:
        """Motion time T [s]."""
        return self.reference.duration_s

    @property
    def end_time_s(self) -> float:
        """End of the simulated interval, T + tail [s]."""
        return self.duration_s + self.scenario.tail_s

    def p_cmd(self, t: Array) -> Array:
        """The commanded point P at times ``t`` [s], ``t.shape + (3,)`` [m]."""
        return self.path.evaluate(t)[0]

    def drive_settings(self) -> dict[str, Any]:
        """The plant's drive, the compensation and the payload, for a result's settings."""
        if self.two_inertia is None:
            k, c = self.scenario.drive_parameters(self.nominal)
        else:
            k, c = self.two_inertia.k, self.two_inertia.c_t
        return {
            "stiffness_nm_per_rad": k.tolist(),
            "damping_nms_per_rad": c.tolist(),
            "drive": self.drive.to_dict(),
            "compensation": self.scenario.compensation,
            "payload_kg": self.scenario.payload_kg,
        }


def build_plan(scenario: Scenario, model: str | Path | None = None) -> Plan:
    """Check ``scenario`` against the arm of ``model`` and build its plan.

    Raises:
        WorkspaceError: IK cannot follow the path.
        ModelError: the model file is missing or malformed.
        DriveError: a two-inertia drive's torque limit cannot hold the arm at rest, or its
            feedforward cannot be bounded on the scenario's profile.
        SimulationError: the arm cannot be held at rest (static equilibrium fails).
    """
    model_file = resolve(model)
    nominal = load_parameters(model_file)
    scenario.check(nominal)
    arm = nominal.with_payload(scenario.payload_kg) if scenario.payload_kg else nominal
    drive = plant_drive(scenario, nominal)
    reference = scenario.motion
    command = build_command(scenario, nominal, str(model_file.resolve()), drive, reference)
    rest = command.values_at_rest()
    undeflected = scenario.initial == "undeflected"
    if isinstance(drive, TwoInertiaDrive):
        if undeflected:  # link and motor on the reference, the springs relaxed
            q0 = reference.at(nominal, np.zeros(1))[1][0]
            return Plan(scenario, reference, model_file, nominal, arm, drive, command, q0, q0)
        eq = two_inertia_equilibrium(arm, drive, rest[0:3], rest[6:9], command.link_feedback_gain)
        return Plan(scenario, reference, model_file, nominal, arm, drive, command, eq.q, eq.theta)
    q_cmd = rest[0:3]
    q0 = q_cmd if undeflected else static_equilibrium(arm, q_cmd, drive.k)  # type: ignore[attr-defined]
    return Plan(scenario, reference, model_file, nominal, arm, drive, command, q0)


def plant_drive(scenario: Scenario, nominal: ArmParameters) -> Drive:
    """The drive the engines simulate for ``scenario`` on the arm ``nominal``.

    The paper's: k and c of the scenario or the model file (the ``feedback`` compensation's
    equivalent stiffer drive, :func:`~agrosim.control.compensation.effective_drive`). A
    two-inertia drive: the scenario's, its k and c_t overridden by the scenario's stiffness and
    damping values when given.
    """
    if scenario.drive is None:
        k, c = effective_drive(scenario, nominal)
        return PaperDrive(_triple(k), _triple(c), scenario.damper)
    changes: dict[str, float] = {}
    if scenario.stiffness_nm_per_rad is not None:
        changes["stiffness_nm_per_rad"] = float(scenario.stiffness_nm_per_rad)
    if scenario.damping_nms_per_rad is not None:
        changes["transmission_damping_nms_per_rad"] = float(scenario.damping_nms_per_rad)
    return scenario.drive.with_values(**changes) if changes else scenario.drive


def _triple(a: Array) -> tuple[float, float, float]:
    return (float(a[0]), float(a[1]), float(a[2]))


def as_plan(case: Scenario | Plan, model: str | Path | None = None) -> Plan:
    """``case`` if it is a plan, else its plan on ``model``."""
    return case if isinstance(case, Plan) else build_plan(case, model)

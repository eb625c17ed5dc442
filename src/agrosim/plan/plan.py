"""A plan: one scenario checked and turned, once, into everything an engine integrates.

scenario → :func:`build_plan` → :class:`Plan` → engine → result. The plan holds the arm as the
model file describes it (what the controller knows), the plant (the same arm with the scenario's
payload), the reference motion (the scenario's path and IK branch, its time law input-shaped if
the scenario names a shaper, :mod:`agrosim.control.schedule`), the drive the engines simulate,
the drive command along that reference, and the state at rest at t = 0.
Engines read a plan; they never call back into the checks, the kinematics or the control layer.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agrosim.control.command import DriveCommand, build_command
from agrosim.control.compensation import effective_drive
from agrosim.control.schedule import scenario_shaping
from agrosim.control.shaping import Shaper
from agrosim.model import ArmParameters, load_parameters
from agrosim.model.files import resolve
from agrosim.physics.equilibrium import static_equilibrium
from agrosim.scenario import LinePath, Scenario
from agrosim.scenario.path import Reference
from agrosim.scenario.segments import ReferenceMotion

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Plan:
    """Everything an engine needs to simulate one scenario."""

    scenario: Scenario
    """What is simulated."""
    reference: ReferenceMotion
    """The commanded motion: the scenario's line and IK branch, its time law shaped by
    :attr:`shaper` if there is one; or a motion given to :func:`build_plan` (a pick cycle's
    :class:`~agrosim.scenario.segments.PiecewiseReference`)."""
    model_file: Path
    """The arm's MJCF file."""
    nominal: ArmParameters
    """The arm as the model file describes it: what any command shaping knows."""
    arm: ArmParameters
    """The plant: the nominal arm with the scenario's payload merged into link 3."""
    stiffness_nm_per_rad: Array
    """Drive stiffness the engines simulate per joint (feedback: its equivalent) [N·m/rad]."""
    damping_nms_per_rad: Array
    """Drive damping the engines simulate, per joint [N·m·s/rad]."""
    command: DriveCommand
    """θ_cmd(t), θ̇_cmd(t)."""
    q0: Array = field(repr=False)
    """Link angles at rest at t = 0 [rad]: static equilibrium, or the command (undeflected)."""
    shaper: Shaper | None = None
    """The input shaper of the reference's time law (``None``: unshaped)."""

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

    def p_cmd(self, t: Array) -> Array:
        """The commanded point P at times ``t`` [s], ``t.shape + (3,)`` [m]."""
        return self.reference.p_cmd(t)

    def drive_settings(self) -> dict[str, Any]:
        """The plant's drive, the compensation and the payload, for a result's settings."""
        k, c = self.scenario.drive_parameters(self.nominal)
        out = {
            "stiffness_nm_per_rad": k.tolist(),
            "damping_nms_per_rad": c.tolist(),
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
        SimulationError: the arm cannot be held at rest (static equilibrium fails).
    """
    model_file = resolve(model)
    nominal = load_parameters(model_file)
    if reference is None:
        scenario.check(nominal)
    arm = nominal.with_payload(scenario.payload_kg) if scenario.payload_kg else nominal
    k, c = effective_drive(scenario, nominal)
    shaper: Shaper | None = None
    if reference is None:
        reference, shaper = scenario_shaping(scenario, nominal)
    command = build_command(scenario, nominal, str(model_file.resolve()), reference)
    rest = command.at_rest()
    q0 = static_equilibrium(arm, rest, k) if scenario.initial == "equilibrium" else rest
    return Plan(scenario, reference, model_file, nominal, arm, k, c, command, q0, shaper)


def as_plan(case: Scenario | Plan, model: str | Path | None = None) -> Plan:
    """``case`` if it is a plan, else its plan on ``model``."""
    return case if isinstance(case, Plan) else build_plan(case, model)

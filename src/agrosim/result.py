"""The output of one simulation, the same for every engine."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agrosim.model import ArmParameters
from agrosim.scenario import Scenario


@dataclass(frozen=True)
class SimulationResult:
    """Time series of one run, sampled on a common grid.

    Arrays have ``n`` rows, one per sample time; the last axis of the (n, 3) arrays is x, y, z
    for positions and θ1, θ2, θ3 for angles.
    """

    engine: str
    """``mujoco`` or ``analytic``."""
    scenario: Scenario
    """What was simulated."""
    t: NDArray[np.float64]
    """Sample times (n,) [s], from 0 to T + tail."""
    p_cmd: NDArray[np.float64]
    """Commanded P (n, 3) [m]."""
    p: NDArray[np.float64]
    """Realised P (n, 3) [m]."""
    q_cmd: NDArray[np.float64]
    """Commanded (drive) angles (n, 3) [rad]."""
    q: NDArray[np.float64]
    """Realised link angles (n, 3) [rad]."""
    settings: dict[str, Any] = field(default_factory=dict)
    """Engine settings (integrator, step, tolerances) and the resolved drive parameters."""

    @property
    def error(self) -> NDArray[np.float64]:
        """Positioning error Δp = p_realised − p_commanded, (n, 3) [m].

        (The paper defines the error as commanded minus realised; the sign is the only difference.)
        """
        return self.p - self.p_cmd

    @property
    def duration_s(self) -> float:
        """Motion time T [s]."""
        return self.scenario.duration_s

    def max_abs_error_m(self, until_s: float | None = None) -> NDArray[np.float64]:
        """Max |Δp| per axis (3,) [m] over samples with t ≤ ``until_s`` (default: all)."""
        sel = slice(None) if until_s is None else self.t <= until_s + 1e-12
        return np.max(np.abs(self.error[sel]), axis=0)

    def summary(self) -> dict[str, Any]:
        """The figures written to ``summary.json``."""
        return {
            "engine": self.engine,
            "scenario": self.scenario_parameters,
            "settings": self.settings,
            "duration_s": self.duration_s,
            "max_abs_error_motion_m": self.max_abs_error_m(self.duration_s).tolist(),
            "max_abs_error_all_m": self.max_abs_error_m().tolist(),
            "final_error_m": self.error[-1].tolist(),
            "samples": int(self.t.size),
        }

    @property
    def scenario_parameters(self) -> dict[str, Any]:
        """Every scenario parameter, drive values resolved, units in the keys."""
        d = self.scenario.to_dict()
        d["stiffness_nm_per_rad"] = self.settings.get("stiffness_nm_per_rad")
        d["damping_nms_per_rad"] = self.settings.get("damping_nms_per_rad")
        return d


def drive_settings(scenario: Scenario, arm: ArmParameters, payload_kg: float) -> dict[str, Any]:
    """The drive part of an engine's settings: the plant's k and c, the remedy, the payload."""
    k, c = scenario.drive_parameters(arm)
    return {
        "stiffness_nm_per_rad": k.tolist(),
        "damping_nms_per_rad": c.tolist(),
        "compensation": scenario.compensation,
        "payload_kg": payload_kg,
    }

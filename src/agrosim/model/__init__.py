"""The arm's model: the MJCF files (package data), their parameters, and their Pinocchio twin.

Owns every number of the robot. May import only :mod:`agrosim.errors` and :mod:`agrosim.choices`.
"""

from __future__ import annotations

from agrosim.model.files import (
    ARM_FILE,
    DATA_DIR,
    DRIVES_DIR,
    SCENE_FILE,
    compiled,
    drive_preset_path,
    load_mujoco,
    model_path,
)
from agrosim.model.parameters import (
    DAMPERS,
    JOINTS,
    SITE_P,
    SPRINGS,
    ArmParameters,
    load_parameters,
    parameters_from_model,
)

__all__ = [
    "ARM_FILE",
    "DAMPERS",
    "DATA_DIR",
    "DRIVES_DIR",
    "JOINTS",
    "SCENE_FILE",
    "SITE_P",
    "SPRINGS",
    "ArmParameters",
    "compiled",
    "drive_preset_path",
    "load_mujoco",
    "load_parameters",
    "model_path",
    "parameters_from_model",
]

"""What to simulate: the path, its speed profile, Table 1's presets, scenario files, checks.

Also reference motions made of segments (:mod:`~agrosim.scenario.segments`), Ruckig's
jerk-limited motions (:mod:`~agrosim.scenario.trajectories`), lines timed under joint limits
(:mod:`~agrosim.scenario.timing`) and pick tasks (:mod:`~agrosim.scenario.task`). The checks
find, before any simulation, a path that IK cannot follow. Drive files are read here too
(:func:`load_drive`, :func:`resolve_drive`). May import
:mod:`agrosim.physics`, :mod:`agrosim.model`, :mod:`agrosim.choices` and :mod:`agrosim.errors`.
"""

from __future__ import annotations

from agrosim.scenario.files import load_drive, load_scenario, read_toml, resolve_drive
from agrosim.scenario.path import PROFILES, LinePath
from agrosim.scenario.scenario import (
    FIGURE_OF_VARIANT,
    TABLE1_END_M,
    TABLE1_START_M,
    TABLE1_VARIANTS,
    Scenario,
    variant,
)

__all__ = [
    "FIGURE_OF_VARIANT",
    "PROFILES",
    "TABLE1_END_M",
    "TABLE1_START_M",
    "TABLE1_VARIANTS",
    "LinePath",
    "Scenario",
    "load_drive",
    "load_scenario",
    "read_toml",
    "resolve_drive",
    "variant",
]

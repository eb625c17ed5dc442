"""agrosim: the compliant RRR fruit-picking arm of Graboś & Boryga, simulated and audited.

The arm runs in MuJoCo and as the paper's analytic model; Pinocchio audits the paper's dynamics.
"""

from __future__ import annotations

from agrosim.errors import AgrosimError
from agrosim.model import ArmParameters, load_mujoco, load_parameters, model_path
from agrosim.scenario import TABLE1_VARIANTS, Scenario, load_scenario, variant

__version__ = "0.1.0"

__all__ = [
    "TABLE1_VARIANTS",
    "AgrosimError",
    "ArmParameters",
    "Scenario",
    "__version__",
    "load_mujoco",
    "load_parameters",
    "load_scenario",
    "model_path",
    "variant",
]

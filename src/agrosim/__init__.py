"""agrosim: the compliant RRR fruit-picking arm of Graboś & Boryga, simulated and audited.

The arm runs in MuJoCo and as the paper's analytic model; Pinocchio audits the paper's dynamics.
The names below are imported on first use, so ``import agrosim`` costs nothing.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.2.0.dev0"

_LAZY = {
    "AgrosimError": "agrosim.errors",
    "ArmParameters": "agrosim.model",
    "load_mujoco": "agrosim.model",
    "load_parameters": "agrosim.model",
    "model_path": "agrosim.model",
    "TABLE1_VARIANTS": "agrosim.scenario",
    "Scenario": "agrosim.scenario",
    "load_scenario": "agrosim.scenario",
    "load_drive": "agrosim.scenario",
    "resolve_drive": "agrosim.scenario",
    "TwoInertiaDrive": "agrosim.physics.two_inertia",
    "variant": "agrosim.scenario",
    "Plan": "agrosim.plan",
    "build_plan": "agrosim.plan",
    "engines": "agrosim.engines",
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module = importlib.import_module(_LAZY[name])
        return module if name == "engines" else getattr(module, name)
    raise AttributeError(f"module 'agrosim' has no attribute {name!r}")

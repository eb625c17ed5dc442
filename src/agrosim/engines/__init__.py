"""Simulation engines with one signature: ``simulate(scenario, ...) -> SimulationResult``."""

from __future__ import annotations

from agrosim.engines.analytic import simulate_analytic
from agrosim.engines.mujoco import simulate_mujoco

ENGINES = ("mujoco", "analytic")

__all__ = ["ENGINES", "simulate_analytic", "simulate_mujoco"]

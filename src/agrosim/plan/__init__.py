"""Plans: a scenario checked and turned once into what every engine integrates.

May import :mod:`agrosim.control`, :mod:`agrosim.scenario`, :mod:`agrosim.physics`,
:mod:`agrosim.model`, :mod:`agrosim.choices` and :mod:`agrosim.errors`.
"""

from __future__ import annotations

from agrosim.plan.plan import Outline, Plan, as_outline, as_plan, build_plan, outline

__all__ = ["Outline", "Plan", "as_outline", "as_plan", "build_plan", "outline"]

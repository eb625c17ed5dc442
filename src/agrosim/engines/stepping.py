"""Each engine's step, chosen or checked against the fastest mode of the plan it integrates.

A fixed step h integrates the arm accurately only while h·|λ| stays small for the fastest
linearised eigenvalue λ along the path (:attr:`agrosim.plan.Plan.modes`); how small is the
engine's own criterion (:data:`agrosim.choices.RK4_MAX_STEP_RATE`,
:data:`~agrosim.choices.MUJOCO_RK4_MAX_STEP_RATE`,
:data:`~agrosim.choices.MUJOCO_FIRST_ORDER_MAX_STEP_RATE`). A step the user gave is checked and
refused, with the largest that would do; without one the engine takes its default step, refined
to the largest divisor of the sample period that meets the criterion. Nothing the user asked for
is changed: a refinement happens only to the engine's own default, and the result says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agrosim.errors import LimitError
from agrosim.physics.kinematics import format_point
from agrosim.plan import Outline


@dataclass(frozen=True)
class Step:
    """The step an engine takes for one plan, and why."""

    timestep_s: float
    """The step [s], a whole divisor of the sample period."""
    default_s: float
    """The engine's default step [s]."""
    rate_per_s: float
    """|λ| of the fastest mode along the path, or an upper bound on it [1/s]."""
    max_rate: float
    """The engine's largest accepted h·|λ|."""

    @property
    def refined(self) -> bool:
        """Whether the default was refined for this plan."""
        return self.timestep_s < self.default_s * (1 - 1e-12)

    def note(self, engine: str) -> str:
        """One line saying that (and why) the step was refined."""
        return (
            f"{engine}'s step refined from {_ms(self.default_s)} to {_ms(self.timestep_s)}: the "
            f"arm's fastest mode (|λ| = {self.rate_per_s:.4g} 1/s) needs h·|λ| ≤ {self.max_rate:g}"
        )


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.4g} ms"


def choose_step(
    plan: Outline,
    requested_s: float | None,
    default_s: float,
    max_rate: float,
    sample_period_s: float,
    method: str,
) -> Step:
    """The step for ``plan``: ``requested_s`` checked, or ``default_s`` refined if needed.

    Args:
        plan: What is integrated; its :attr:`~agrosim.plan.Plan.modes` give the fastest |λ|.
        requested_s: The step the user gave [s], or ``None`` for the engine's choice.
        default_s: The engine's default step [s], a divisor of the sample period.
        max_rate: Largest accepted h·|λ| for this method.
        sample_period_s: The output spacing [s]; every step divides it.
        method: The method's name for messages (``"MuJoCo's RK4"``).

    Raises:
        LimitError: ``requested_s`` is too large (``setting`` = ``"timestep"``), naming the mode
            and the largest step that divides the sample period and meets the criterion.
    """
    modes = plan.modes
    candidate = requested_s if requested_s is not None else default_s
    if candidate * modes.rate_bound_per_s <= max_rate:  # cleared without solving for the modes
        return Step(candidate, candidate, modes.rate_bound_per_s, max_rate)
    rate = modes.fastest_rate_per_s
    # The fewest steps per sample that meet h·|λ| ≤ max_rate.
    per_sample = max(1, math.ceil(sample_period_s * rate / max_rate * (1 - 1e-12)))
    largest = sample_period_s / per_sample
    if requested_s is not None:
        if requested_s * rate > max_rate * (1 + 1e-12):
            mode = modes.fastest
            kind = "overdamped" if mode.overdamped else f"{mode.f_n_hz:.4g} Hz, ζ = {mode.zeta:.3g}"
            raise LimitError(
                f"the step {requested_s:g} s is too large for {method}: the arm's fastest mode "
                f"(|λ| = {rate:.4g} 1/s, {kind}, at P = "
                f"{format_point(np.array(modes.fastest_at_m))} m) gives h·|λ| = "
                f"{requested_s * rate:.3g}, above the {max_rate:g} this method is accurate to; "
                f"the largest step that meets it and divides the {_ms(sample_period_s)} sample "
                f"period is {largest:.6g} s",
                "timestep",
                largest,
            )
        return Step(requested_s, requested_s, rate, max_rate)
    default_per_sample = round(sample_period_s / default_s)
    step = sample_period_s / max(per_sample, default_per_sample)
    return Step(step, default_s, rate, max_rate)

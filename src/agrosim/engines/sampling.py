"""Sampling: the output sample times every engine shares, and integration steps per sample."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from agrosim.errors import ScenarioError


def sample_times(end_time_s: float, sample_period_s: float) -> NDArray[np.float64]:
    """Sample times 0, h, 2h, …, up to and including the last one ≤ ``end_time_s`` [s]."""
    if not (math.isfinite(sample_period_s) and sample_period_s > 0):
        raise ScenarioError(f"sample period = {sample_period_s!r} s must be finite and > 0")
    n = math.floor(end_time_s / sample_period_s + 1e-9)
    return sample_period_s * np.arange(n + 1, dtype=np.float64)


def steps_per_sample(sample_period_s: float, timestep_s: float) -> int:
    """Integration steps between samples; the sample period must be a multiple of the step."""
    if not (math.isfinite(timestep_s) and timestep_s > 0):
        raise ScenarioError(f"timestep = {timestep_s!r} s must be finite and > 0")
    ratio = sample_period_s / timestep_s
    stride = round(ratio)
    if stride < 1 or abs(ratio - stride) > 1e-9 * ratio:
        raise ScenarioError(
            f"timestep = {timestep_s:g} s must divide the {sample_period_s:g} s sample period "
            f"into whole steps: use {sample_period_s:g} s / n, e.g. {sample_period_s / 4:g} or "
            f"{sample_period_s / 8:g} s"
        )
    return stride

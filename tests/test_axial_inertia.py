"""MuJoCo needs J_X > 0; the file's 1e-6 kg·m² must not matter: effect on Δp below 1 µm."""

from __future__ import annotations

import numpy as np
import pytest

from agrosim.engines import simulate_analytic
from agrosim.scenario import variant


@pytest.mark.parametrize("name", ["III"])
def test_tiny_axial_inertia_changes_error_by_less_than_a_micrometre(arm, name):
    s = variant(name)
    with_tiny = simulate_analytic(s, arm=arm)
    exact = simulate_analytic(s, arm=arm.with_axial_inertia(0.0))  # the paper's J_X = 0
    gap = np.abs(with_tiny.error - exact.error).max()
    assert 0 < gap < 1e-6, f"axial inertia changes Δp by {gap * 1e9:.3f} nm"

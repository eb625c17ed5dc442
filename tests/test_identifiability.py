"""What the published maxima and the paper's limits pin down: the joint-speed threshold, the
effect of each open choice, the fit's misfit valley and the modes at the fit."""

from __future__ import annotations

import itertools
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from agrosim.choices import (
    FIT_MISFIT_LEVELS,
    JOINT_SPEED_THRESHOLD_TOL_MPS,
    MODELLING_CHOICES,
)
from agrosim.model import load_parameters
from agrosim.plan import build_plan
from agrosim.scenario import Scenario, variant
from agrosim.scenario.checks import joint_speed_excess, joint_speed_threshold
from agrosim.studies.factorial import ChoiceResult, choice_effects, scan
from agrosim.studies.valley import fit_modes, fit_valley, half_period_ratio

ARM = load_parameters()


def _simulate(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "agrosim", "simulate", *args],
        capture_output=True,
        text=True,
        check=False,
    )


def test_joint_speed_threshold_is_where_strict_starts_to_refuse():
    th = joint_speed_threshold(ARM, Scenario())
    assert th is not None
    assert 0 < th.above_mps - th.below_mps <= JOINT_SPEED_THRESHOLD_TOL_MPS
    assert th.excess.speed_rad_s > 2 * np.pi
    above = [f"{th.above_mps!r}", "--amax", f"{5 * th.above_mps!r}"]
    below = [f"{th.below_mps!r}", "--amax", f"{5 * th.below_mps!r}"]
    refused = _simulate("--vmax", *above, "--strict", "--engine", "analytic-rk4")
    assert refused.returncode == 2
    assert f"joint {th.excess.joint} is commanded" in refused.stderr
    assert "(--strict)" in refused.stderr
    accepted = _simulate("--vmax", *below, "--strict", "--engine", "analytic-rk4", "--tail", "0.01")
    assert accepted.returncode == 0, accepted.stderr
    assert "warning" not in accepted.stderr


def test_joint_speed_threshold_does_not_hinge_on_the_check_sampling():
    """Ten times denser sampling of the path finds the same edge, to the bisection's width."""
    coarse = joint_speed_threshold(ARM, Scenario())
    dense = joint_speed_threshold(ARM, Scenario(), samples=20001)
    assert coarse is not None and dense is not None
    assert abs(dense.above_mps - coarse.above_mps) <= JOINT_SPEED_THRESHOLD_TOL_MPS
    # At the threshold the profile has no cruise (v_max > 5 s⁻¹ · L / ... ): the peak joint speed
    # sits at the profile's peak, which both samplings hit.
    s = Scenario(vmax_mps=coarse.above_mps, amax_mps2=5 * coarse.above_mps)
    assert joint_speed_excess(ARM, s, 20001)


def test_choice_effects_recover_a_known_linear_factorial():
    """Maxima built as base + one known offset per switched choice: the effects are the offsets."""
    names = [c.name for c in MODELLING_CHOICES]
    offsets = {c.name: 1e-3 * (i + 1) for i, c in enumerate(MODELLING_CHOICES)}
    results = []
    for values in itertools.product(*(c.values for c in MODELLING_CHOICES)):
        choice = dict(zip(names, values, strict=True))
        shift = sum(offsets[c.name] for c in MODELLING_CHOICES if choice[c.name] != c.default)
        base = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]]) * 1e-3
        axes = base + shift
        results.append(
            ChoiceResult(
                choice,
                tuple(axes[:, 2]),  # type: ignore[arg-type]
                tuple(tuple(r) for r in axes),
                tuple(np.linalg.norm(base, axis=1) + shift),  # type: ignore[arg-type]
            )
        )
    effects = {e.choice: e for e in choice_effects(results)}
    assert set(effects) == set(names)
    for name, e in effects.items():
        np.testing.assert_allclose(np.array(e.change_m)[:, :3], offsets[name], rtol=1e-12)
        np.testing.assert_allclose(np.array(e.change_m)[:, 3], offsets[name], rtol=1e-12)
        assert e.largest_m == pytest.approx(offsets[name], rel=1e-12)
        assert e.largest_any_m == pytest.approx(offsets[name], rel=1e-12)


FIT_K, FIT_C = 62510.0, 1082.6
"""Near the reproduction's fit [N·m/rad], [N·m·s/rad]; the valley is mapped around it."""


@pytest.fixture(scope="module")
def valley():
    base = Scenario(damper="absolute", profile="trapezoid", branch="up", initial="equilibrium")
    fit = scan(
        None,
        replace(base, stiffness_nm_per_rad=FIT_K),
        "derived",
        "damping_nms_per_rad",
        np.array([FIT_C]),
    )[0]
    return fit_valley(None, fit)


def test_valley_regions_are_nested_around_the_fit(valley):
    tight, loose = (valley.region(level) for level in FIT_MISFIT_LEVELS)
    assert valley.fit_misfit < FIT_MISFIT_LEVELS[0]
    for r in (tight, loose):
        assert None not in (*r.stiffness_nm_per_rad, *r.lag_s)  # closed inside the grid
    assert loose.stiffness_nm_per_rad[0] < tight.stiffness_nm_per_rad[0] < FIT_K
    assert FIT_K < tight.stiffness_nm_per_rad[1] < loose.stiffness_nm_per_rad[1]
    assert loose.lag_s[0] < tight.lag_s[0] < FIT_C / FIT_K < tight.lag_s[1] < loose.lag_s[1]
    # The valley: c/k is pinned far more tightly than k.
    spread_k = tight.stiffness_nm_per_rad[1] / tight.stiffness_nm_per_rad[0]
    spread_lag = tight.lag_s[1] / tight.lag_s[0]
    assert spread_lag - 1 < 0.5 * (spread_k - 1)


MISFIT_INTERPOLATION_TOL = 1e-3
"""|interpolated − simulated| misfit: a tenth of the tightest reported level (1 %). The splines of
variants I and II are exact to ~1e-6 here; III's maximum switches peaks below the grid's k, which
costs its spline up to ~7e-4 near the grid's low-k edge (measured against a 25 × 41 direct grid)."""


def test_valley_interpolation_matches_direct_runs(valley):
    from agrosim.studies.valley import _misfits

    rng = np.random.default_rng(7)
    inside = np.argwhere(valley.fine_misfit <= FIT_MISFIT_LEVELS[-1])
    pick = inside[rng.choice(len(inside), 8, replace=False)]
    k = valley.fine_stiffness_nm_per_rad[pick[:, 0]]
    lag = valley.fine_lag_s[pick[:, 1]]
    base = Scenario(damper="absolute", profile="trapezoid", branch="up", initial="equilibrium")
    direct = np.abs(_misfits(None, base, "derived", k, lag)).max(axis=1)
    np.testing.assert_allclose(
        valley.fine_misfit[pick[:, 0], pick[:, 1]], direct, atol=MISFIT_INTERPOLATION_TOL
    )
    assert valley.check_error <= MISFIT_INTERPOLATION_TOL


def test_half_period_ratio_known_answers_and_a_damped_oscillator():
    assert half_period_ratio(0.0) == 1.0
    assert half_period_ratio(1 / np.sqrt(2)) == pytest.approx(np.exp(-np.pi), rel=1e-12)
    assert half_period_ratio(1.0) == 0.0
    # x'' + 2ζω x' + ω² x = 0 from x = 1 at rest: its first two extrema are 1 and −ratio.
    from scipy.integrate import solve_ivp

    zeta, w = 0.3, 2 * np.pi
    sol = solve_ivp(
        lambda _t, y: [y[1], -2 * zeta * w * y[1] - w**2 * y[0]],
        (0, 2),
        [1.0, 0.0],
        rtol=1e-11,
        atol=1e-13,
        dense_output=True,
    )
    t = np.linspace(0, 2, 200001)
    assert -sol.sol(t)[0].min() == pytest.approx(half_period_ratio(zeta), rel=1e-6)


def test_modes_with_the_printed_drives_at_the_end_pose():
    """Known answer from an independent computation: 8.58 Hz and 17.6 Hz damped, at the end."""
    plan = build_plan(variant("III"))
    _, end = fit_modes(ARM, plan.scenario, 25000.0, 200.0)
    f_d = sorted(m.f_d_hz for m in end.modes)
    assert f_d[0] == pytest.approx(8.58, abs=0.01)
    assert f_d[-1] == pytest.approx(17.6, abs=0.05)
    assert not any(m.overdamped for m in end.modes)


def test_modes_at_the_fit_are_nearly_critical():
    plan = build_plan(variant("III"))
    for pose in fit_modes(ARM, plan.scenario, FIT_K, FIT_C):
        under = [m.zeta for m in pose.modes if not m.overdamped]
        assert len(under) == 2 and min(under) > 0.7
        assert any(m.overdamped for m in pose.modes)

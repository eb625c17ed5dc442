"""The speed profiles: exact ruckig sampling, limits, continuity, breakpoints, derivatives."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from agrosim.choices import PROFILE, TABLE1_VARIANTS
from agrosim.errors import ScenarioError
from agrosim.scenario import variant
from agrosim.scenario.profiles import PROFILES, SCurveProfile, SmoothJerkProfile

L = variant("III").path.length_m
CASES = [(v, a, a / 0.05) for v, a in TABLE1_VARIANTS.values()] + [
    (10.0, 18.551, 371.0),  # v_max not reached
    (3.71, 200.0, 4000.0),  # a_max not reached
]


def test_every_profile_choice_has_a_class():
    assert tuple(PROFILES) == PROFILE.values


def test_scurve_sampling_is_ruckigs_own():
    """Our piecewise-cubic evaluation equals ruckig's own at_time to rounding (1e-12)."""
    import ruckig

    v, a, j = 3.71, 18.551, 371.02
    p = SCurveProfile(L, v, a, j)
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [L]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    traj = ruckig.Trajectory(1)
    ruckig.Ruckig(1).calculate(inp, traj)
    t = np.linspace(0, traj.duration, 3001)
    ref = np.array([[x[0] for x in traj.at_time(float(ti))] for ti in t]).T
    np.testing.assert_allclose(p.derivatives(t, 2), ref, rtol=0, atol=1e-12)
    assert p.duration_s == pytest.approx(traj.duration, abs=1e-15)


@pytest.mark.parametrize("cls", [SCurveProfile, SmoothJerkProfile])
@pytest.mark.parametrize(("v", "a", "j"), CASES)
def test_limits_rest_to_rest_and_length(cls, v, a, j):
    p = cls(L, v, a, j)
    t = np.linspace(-0.05, p.duration_s + 0.05, 40001)
    d = p.derivatives(t, 4)
    assert np.all(d[1] <= v * (1 + 1e-12)) and np.all(d[1] >= -1e-12)
    assert np.max(np.abs(d[2])) <= a * (1 + 1e-12)
    assert np.max(np.abs(d[3])) <= j * (1 + 1e-12)
    assert d[0][0] == 0 and d[0][-1] == pytest.approx(L, abs=1e-12)
    np.testing.assert_array_equal(d[1:, 0], 0)
    np.testing.assert_array_equal(d[1:, -1], 0)
    bp = p.breakpoints_s
    assert list(bp) == sorted(bp) and bp[-1] == pytest.approx(p.duration_s)
    np.testing.assert_array_equal(np.stack(p.evaluate(t)), d[:3])


@pytest.mark.parametrize("kind", PROFILE.values)
def test_each_derivative_is_the_rate_of_the_one_before(kind):
    """Central differences inside each piece (2δ from its ends), truncation O(δ²)."""
    p = variant("III", profile=kind).path.profile
    delta = 1e-5
    for lo, hi in itertools.pairwise([0.0, *p.breakpoints_s]):
        t = np.linspace(lo + 2 * delta, hi - 2 * delta, 50)
        dp, dm, d0 = p.derivatives(t + delta), p.derivatives(t - delta), p.derivatives(t)
        for k in range(4):
            fd = (dp[k] - dm[k]) / (2 * delta)
            assert np.max(np.abs(fd - d0[k + 1])) <= 1e-6 * max(1.0, np.max(np.abs(d0[k + 1])))


@pytest.mark.parametrize("kind", PROFILE.values)
def test_continuous_derivatives_is_what_the_breakpoints_show(kind):
    """Derivatives up to ``continuous_derivatives`` are continuous; the next one steps somewhere
    (for smooth-jerk the fifth, which no profile gives; its snap's rate does change sign)."""
    p = variant("III", profile=kind).path.profile
    n, eps = p.continuous_derivatives, 1e-9
    scale = np.array([L, 3.71, 18.551, 371.02, 371.02 * 200])
    worst = np.zeros(5)
    for b in (0.0, *p.breakpoints_s):
        jump = np.abs(p.derivatives(np.array(b + eps)) - p.derivatives(np.array(b - eps))) / scale
        worst = np.maximum(worst, jump)
    assert np.all(worst[: n + 1] < 1e-5), worst
    if n < 4:
        assert worst[n + 1] > 1e-3, worst


def test_scurve_jerk_steps_by_jmax_and_smooth_jerk_snap_is_bounded():
    p = SCurveProfile(L, 3.71, 18.551, 371.02)
    b = p.breakpoints_s[0]
    jump = p.derivatives(np.array(b + 1e-9))[3] - p.derivatives(np.array(b - 1e-9))[3]
    assert abs(jump) == pytest.approx(371.02, rel=1e-9)
    q = SmoothJerkProfile(L, 3.71, 18.551, 371.02)
    d = q.derivatives(np.linspace(0, q.duration_s, 200001), 4)
    tj = 2 * 18.551 / 371.02
    assert np.max(np.abs(d[4])) == pytest.approx(np.pi * 371.02 / tj, rel=1e-6)


def test_jerk_limits_are_validated_and_belong_to_the_scurves():
    with pytest.raises(ScenarioError, match="jmax"):
        SCurveProfile(L, 3.71, 18.551, 0.0)
    with pytest.raises(ScenarioError, match="jmax"):
        SmoothJerkProfile(L, 3.71, 18.551, float("nan"))
    with pytest.raises(ScenarioError, match=r"jmax = 100\.0 m/s³ applies to the scurve"):
        variant("III", jmax_mps3=100.0)
    s = variant("III", profile="scurve")
    assert s.jerk_limit_mps3 == pytest.approx(18.551 / 0.05)
    assert variant("III", profile="scurve", jmax_mps3=100.0).path.profile.jmax_mps3 == 100.0
    trap = variant("III").path.profile
    np.testing.assert_array_equal(trap.derivatives(np.array([0.1, 0.3]), 4)[3:], 0)


def test_smooth_profiles_take_longer_than_the_trapezoid():
    """Same v_max and a_max: the jerk limit costs time (III: 0.600, 0.650, 0.700 s)."""
    T = [variant("III", profile=k).duration_s for k in ("trapezoid", "scurve", "smooth-jerk")]
    assert T[0] < T[1] < T[2]
    np.testing.assert_allclose(T, [0.6, 0.65, 0.70], atol=1e-4)

"""The batched engines against the per-case engines."""

from __future__ import annotations

import numpy as np
import pytest

from agrosim import engines
from agrosim.scenario import variant

# The batched RK4 at 0.5 ms and MuJoCo at 0.25 ms differ by ~6e-6 of the max error (measured);
# the sweep requirement is 1e-4.
MAX_REL = 1e-4


def test_batch_matches_mujoco_on_mixed_cases():
    cases = [
        variant("III"),
        variant("II", damper="absolute", profile="sine"),
        variant("III", stiffness_nm_per_rad=12000.0, damping_nms_per_rad=120.0, tail_s=0.2),
        variant("III", branch="down", initial="undeflected"),
    ]
    r = engines.get("analytic-rk4").simulate_batch(cases)
    mj = engines.get("mujoco")
    for i, s in enumerate(cases):
        m = mj.simulate(s)
        ref = m.max_abs_error_m(s.duration_s)
        assert np.abs(r.max_abs_error_motion_m[i] - ref).max() <= MAX_REL * ref.max()
        assert np.abs(r.max_abs_error_all_m[i] - m.max_abs_error_m()).max() <= MAX_REL * ref.max()
        np.testing.assert_allclose(r.final_error_m[i], m.error[-1], atol=MAX_REL * ref.max())
        assert r.duration_s[i] == pytest.approx(s.duration_s)


def test_batch_printed_equations_match_the_adaptive_engine():
    s = variant("III")
    r = engines.get("analytic-rk4", equations="printed").simulate_batch([s])
    a = engines.get("analytic", equations="printed").simulate(s)
    ref = a.max_abs_error_m(s.duration_s)
    assert np.abs(r.max_abs_error_motion_m[0] - ref).max() <= MAX_REL * ref.max()


def test_payload_in_batch_matches_a_heavier_link_three():
    light, heavy = variant("III", tail_s=0.1), variant("III", tail_s=0.1, payload_kg=1.0)
    r = engines.get("analytic-rk4").simulate_batch([light, heavy])
    a = engines.get("analytic").simulate(heavy)
    ref = a.max_abs_error_m(heavy.duration_s)
    assert np.abs(r.max_abs_error_motion_m[1] - ref).max() <= MAX_REL * ref.max()
    assert r.max_abs_error_motion_m[1].max() > r.max_abs_error_motion_m[0].max()


def test_payload_merge_by_hand(arm):
    heavy = arm.with_payload(5.3)  # equal mass at P: centre of mass moves to 3/4 of the link
    assert heavy.m3 == pytest.approx(10.6)
    assert heavy.r3 == pytest.approx(0.75)
    # parallel axis: 5.3 (0.25)² + 5.3 (0.25)² = 0.6625 kg·m²
    assert heavy.J_Z3 == pytest.approx(0.442 + 0.6625)


def test_kernel_terms_match_the_dynamics_module(arm):
    from tests.conftest import random_joint_angles

    from agrosim.engines import kernel
    from agrosim.engines.rk4 import case_parameters
    from agrosim.physics.dynamics import terms
    from agrosim.plan import build_plan

    rng = np.random.default_rng(11)
    plan = build_plan(variant("I"))
    for a in (arm, arm.with_payload(0.7)):
        row = case_parameters(a, np.ones(3), np.ones(3), plan)
        q = random_joint_angles(rng, 200)
        qd = rng.normal(0, 3, q.shape)
        for equations in ("derived", "printed"):
            if equations == "printed" and a is not arm:
                continue
            M, h, G = terms(
                a.with_axial_inertia(0.0) if equations == "printed" else a, q, qd, equations
            )
            got = np.array(
                [
                    kernel.terms_scalar(row, *qi, *wi, equations == "printed")
                    for qi, wi in zip(q, qd, strict=True)
                ]
            )
            want = np.column_stack([M[:, 0, 0], M[:, 1, 1], M[:, 1, 2], M[:, 2, 2], h, G[:, 1:]])
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_mujoco_batch_matches_single_runs_with_payload():
    cases = [
        variant("III", tail_s=0.2, payload_kg=1.0),
        variant("II", damper="relative", tail_s=0.1),
        variant("III", stiffness_nm_per_rad=15000.0, tail_s=0.3, payload_kg=0.5),
    ]
    mj = engines.get("mujoco", nthread=2)
    r = mj.simulate_batch(cases)
    for i, s in enumerate(cases):
        single = mj.simulate(s)
        np.testing.assert_array_equal(
            r.max_abs_error_motion_m[i], single.max_abs_error_m(s.duration_s)
        )
        np.testing.assert_array_equal(r.max_abs_error_all_m[i], single.max_abs_error_m())
        np.testing.assert_array_equal(r.final_error_m[i], single.error[-1])
    # The payload merge agrees between MuJoCo (model edit) and the analytic model (parameters).
    a = engines.get("analytic").simulate(cases[0])
    ref = a.max_abs_error_m(cases[0].duration_s)
    assert np.abs(r.max_abs_error_motion_m[0] - ref).max() <= MAX_REL * ref.max()


def test_rk4_time_series_matches_mujoco_pointwise():
    s = variant("III")
    rk = engines.get("analytic-rk4").simulate(s)
    mj = engines.get("mujoco").simulate(s)
    np.testing.assert_array_equal(rk.t, mj.t)
    # The batched RK4's steps end at the trapezoid's corners: it agrees with the adaptive engine
    # to 1.9e-10 m (measured), and the gap to MuJoCo, 6.5e-8 m, is MuJoCo's own.
    assert np.abs(rk.error - mj.error).max() < 2e-7
    an = engines.get("analytic").simulate(s)
    assert np.abs(rk.error - an.error).max() < 1e-9

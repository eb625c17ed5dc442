"""Command shaping: each remedy does what it claims, on every engine."""

from __future__ import annotations

import numpy as np
import pytest

from agrosim.compensation import effective_drive, shaped_command
from agrosim.engines import simulate_analytic, simulate_mujoco
from agrosim.engines.batch import simulate_batch
from agrosim.equilibrium import static_equilibrium
from agrosim.scenario import variant

FEEDFORWARD_TARGET_M = 1e-4  # the bound on variant III with the nominal model


@pytest.mark.parametrize("damping", ["absolute", "relative"])
def test_feedforward_removes_the_error_on_every_engine(damping):
    s = variant("III", compensation="feedforward", damping=damping)
    none = simulate_mujoco(variant("III", damping=damping)).max_abs_error_m().max()
    for r in (simulate_mujoco(s), simulate_analytic(s)):
        assert r.max_abs_error_m().max() < FEEDFORWARD_TARGET_M
    assert simulate_batch([s]).max_abs_error_all_m.max() < FEEDFORWARD_TARGET_M
    assert none > 5e-3  # without it the error is millimetres


def test_static_compensation_cancels_the_sag_at_rest(arm):
    s = variant("I", compensation="static")
    r = simulate_mujoco(s)
    np.testing.assert_allclose(r.error[0], 0, atol=1e-9)  # at rest: exactly on target
    # Settled at the end too: the braking transient (≈ 8 Hz, ζ ≈ 0.2) has decayed below 1 µm.
    np.testing.assert_allclose(r.error[-1], 0, atol=1e-6)
    # The command is the reference plus K⁻¹G, so the equilibrium link angle is the reference.
    q_c = shaped_command(s, arm, np.array([-1e-9]))[0][0]
    q_ref = s.reference(arm, np.zeros(1))[1][0]
    np.testing.assert_allclose(
        static_equilibrium(arm, q_c, np.array(arm.stiffness)), q_ref, atol=1e-12
    )


def test_feedforward_command_solves_the_inverse_dynamics(arm):
    """θ_c is such that the drive torque equals Pinocchio's rnea along the reference."""
    from agrosim.dynamics import inverse_dynamics

    for damping in ("absolute", "relative"):
        s = variant("II", compensation="feedforward", damping=damping)
        t = np.linspace(0.05, s.duration_s - 0.05, 50)
        t = t[np.min(np.abs(t[:, None] - np.array(s.path.profile.breakpoints_s)), axis=1) > 5e-3]
        q_c, qd_c = shaped_command(s, arm, t)
        _, q, qd, qdd = s.reference(arm, t)
        k, c = np.array(arm.stiffness), np.array(arm.damping)
        drive = k * (q_c - q) + (c * (qd_c - qd) if damping == "relative" else -c * qd)
        np.testing.assert_allclose(drive, inverse_dynamics(arm, q, qd, qdd), atol=1e-4)


def test_feedback_is_an_equivalent_stiffer_drive(arm):
    s = variant("III", compensation="feedback", feedback_gain=4.0, damping="relative")
    k, c = effective_drive(s, arm)
    np.testing.assert_allclose(k, 5 * np.array(arm.stiffness))
    np.testing.assert_allclose(c, 5 * np.array(arm.damping))
    assert effective_drive(variant("III", compensation="feedback"), arm)[1][0] == 200.0


def test_model_errors_and_payload_degrade_feedforward_but_feedback_recovers():
    base = {"compensation": "feedforward"}
    cases = [
        variant("III", **base),
        variant("III", **base, controller_stiffness_scale=0.9),
        variant("III", compensation="feedback", controller_stiffness_scale=0.9),
        variant("III", **base),
    ]
    r = simulate_batch(cases, payload_kg=[0, 0, 0, 1.0]).max_norm_error_motion_m
    assert r[1] > 10 * r[0]  # a 10 % stiffness error costs the feedforward a lot
    assert r[2] < 0.3 * r[1]  # link-side feedback takes most of it back
    assert r[3] > 10 * r[0]  # so does an unknown payload


def test_reproduce_reports_the_remedies(tmp_path):
    from agrosim.remedies import frontier

    f = frontier(n_grid=6, bisections=2, remedies=("none", "static"))
    assert f.limit_mps[("none", 1e-3)] is None  # the static sag alone exceeds 1 mm
    assert 0.05 < f.limit_mps[("static", 5e-3)] < 12
    assert (
        f.limit_mps[("static", 1e-3)]
        < f.limit_mps[("static", 2e-3)]
        < f.limit_mps[("static", 5e-3)]
    )

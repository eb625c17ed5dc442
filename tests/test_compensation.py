"""Command shaping: each compensation does what it claims, on every engine."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from agrosim import engines
from agrosim.control.compensation import effective_drive
from agrosim.physics.equilibrium import static_equilibrium
from agrosim.plan import build_plan
from agrosim.scenario import variant

# Max |Δp| [m] of the nominal feedforward on variant III, per engine and damper reading: what
# remains is numerics, not physics (the exact feedforward makes the link follow the reference).
# Measured: MuJoCo 1.15e-7 (the command jumps at the trapezoid's corners, held at its exact step
# mean), the adaptive engine 6.0e-12 (the relative damper's filter is exact for the piecewise-
# cubic torque), the batched RK4 1.6e-10 (its steps end at the corners). Each bound is ~3× its
# measurement, and all are below the 1 µm the report promises.
FEEDFORWARD_RESIDUAL_M = {
    ("mujoco", "absolute"): 4e-7,
    ("mujoco", "relative"): 4e-7,
    ("analytic", "absolute"): 2e-11,
    ("analytic", "relative"): 2e-11,
    ("analytic-rk4", "absolute"): 5e-10,
    ("analytic-rk4", "relative"): 5e-10,
}


@pytest.mark.parametrize("damper", ["absolute", "relative"])
def test_feedforward_removes_the_error_on_every_engine(damper):
    plan = build_plan(variant("III", compensation="feedforward", damper=damper))
    none = engines.get("mujoco").simulate(variant("III", damper=damper)).max_abs_error_m().max()
    assert none > 5e-3  # without it the error is millimetres
    for name in engines.names():
        residual = engines.get(name).simulate(plan).max_abs_error_m().max()
        assert residual < FEEDFORWARD_RESIDUAL_M[(name, damper)] <= 1e-6, (name, residual)


def test_static_compensation_cancels_the_sag_at_rest(arm):
    plan = build_plan(variant("I", compensation="static"))
    r = engines.get("mujoco").simulate(plan)
    np.testing.assert_allclose(r.error[0], 0, atol=1e-9)  # at rest: exactly on target
    # Settled at the end too: the braking transient (≈ 8 Hz, ζ ≈ 0.2) has decayed below 1 µm.
    np.testing.assert_allclose(r.error[-1], 0, atol=1e-6)
    # The command is the reference plus K⁻¹G, so the equilibrium link angle is the reference.
    q_ref = plan.scenario.reference(arm, np.zeros(1))[1][0]
    k = np.array(arm.stiffness_nm_per_rad)
    np.testing.assert_allclose(
        static_equilibrium(arm, plan.command.at_rest(), k), q_ref, atol=1e-12
    )


def test_feedforward_command_solves_the_inverse_dynamics(arm):
    """θ_c is such that the drive torque equals the inverse dynamics along the reference."""
    from agrosim.physics.dynamics import inverse_dynamics

    for damper in ("absolute", "relative"):
        plan = build_plan(variant("II", compensation="feedforward", damper=damper))
        s = plan.scenario
        t = np.linspace(0.05, s.duration_s - 0.05, 50)
        t = t[np.min(np.abs(t[:, None] - np.array(s.path.profile.breakpoints_s)), axis=1) > 5e-3]
        q_c, qd_c = plan.command.sample(t)
        _, q, qd, qdd = s.reference(arm, t)
        k, c = np.array(arm.stiffness_nm_per_rad), np.array(arm.damping_nms_per_rad)
        drive = k * (q_c - q) + (c * (qd_c - qd) if damper == "relative" else -c * qd)
        np.testing.assert_allclose(drive, inverse_dynamics(arm, q, qd, qdd), atol=1e-4)


def test_torque_interpolation_error_is_what_the_docstring_says(arm):
    """The spline of Pinocchio's torque between nodes 2 ms apart errs by ≤ 3e-8 of its largest
    value (measured 2.3e-8 on variant III, 2e-9 on II, 1.4e-10 on I)."""
    from agrosim.control.compensation import (
        PiecewiseTorque,
        controller_model,
        rnea_function,
    )
    from agrosim.model import model_path

    model = controller_model(str(model_path().resolve()), 1.0)
    for name in ("I", "II", "III"):
        s = variant(name)
        torque = PiecewiseTorque(s.motion, arm, rnea_function(model))
        t = np.linspace(0, s.duration_s, 20001)[1:-1]
        t = t[np.min(np.abs(t[:, None] - np.array(s.path.profile.breakpoints_s)), axis=1) > 1e-6]
        _, q, qd, qdd = s.reference(arm, t)
        exact = rnea_function(model)(q, qd, qdd)
        assert np.abs(torque(t)[0] - exact).max() <= 3e-8 * np.abs(exact).max(), name


def test_feedback_is_an_equivalent_stiffer_drive(arm):
    s = variant("III", compensation="feedback", feedback_gain=4.0, damper="relative")
    k, c = effective_drive(s, arm)
    np.testing.assert_allclose(k, 5 * np.array(arm.stiffness_nm_per_rad))
    np.testing.assert_allclose(c, 5 * np.array(arm.damping_nms_per_rad))
    assert effective_drive(variant("III", compensation="feedback"), arm)[1][0] == 200.0


def test_model_errors_and_payload_degrade_feedforward_but_feedback_recovers():
    base = {"compensation": "feedforward"}
    cases = [
        variant("III", **base),
        variant("III", **base, controller_stiffness_scale=0.9),
        variant("III", compensation="feedback", controller_stiffness_scale=0.9),
        variant("III", **base, payload_kg=1.0),
    ]
    r = engines.get("analytic-rk4").simulate_batch(cases).max_norm_error_motion_m
    assert r[1] > 10 * r[0]  # a 10 % stiffness error costs the feedforward a lot
    assert r[2] < 0.3 * r[1]  # link-side feedback takes most of it back
    assert r[3] > 10 * r[0]  # so does an unknown payload


def test_frontier_limits_bracket_the_tolerance():
    """Each limit the frontier reports is within tolerance, and the bracket's top is not."""
    from agrosim.studies.robustness import frontier
    from agrosim.studies.sweep import SweepGrid, run_sweep

    f = frontier(n_grid=6, bisections=4, compensations=("none", "static"))
    assert f.limit_mps[("none", 1e-3)] is None  # the static sag alone exceeds 1 mm
    limits = [f.limit_mps[("static", tol)] for tol in (1e-3, 2e-3, 5e-3)]
    assert limits[0] < limits[1] < limits[2]
    ratio = (12 / 0.05) ** (1 / 5 / 2**4)  # a 6-point geometric grid, then 4 bisections
    for tol, v in zip((1e-3, 2e-3, 5e-3), limits, strict=True):
        rows = run_sweep(
            SweepGrid(
                vmax_mps=(v, ratio * v * (1 + 1e-9)),
                amax_ratio=5.0,
                compensation=("static",),
                engine="analytic-rk4",
                tail_s=0.1,
            )
        )
        assert rows[0]["max_norm_error_m"] <= tol < rows[1]["max_norm_error_m"], (tol, v)


def test_mujoco_holds_a_jumping_command_at_its_exact_step_mean():
    """The feedforward of the trapezoid jumps at its corners: auto timing holds the exact mean;
    the midpoint misses the part of a step after a jump (measured 3.1e-6 against 1.15e-7 m)."""
    plan = build_plan(variant("III", compensation="feedforward"))
    assert not plan.command.continuous
    auto = engines.get("mujoco")
    assert auto.control_scheme(plan) == "mean"  # type: ignore[attr-defined]
    mean = auto.simulate(plan).max_abs_error_m().max()
    mid = engines.get("mujoco", control_timing="midpoint").simulate(plan).max_abs_error_m().max()
    assert mid > 10 * mean


def test_the_relative_filter_is_exact_for_its_cubic_forcing():
    """Against a tight adaptive solution of c ė + k e = τ(t) across the trapezoid's jumps."""
    from scipy.integrate import solve_ivp

    plan = build_plan(variant("III", compensation="feedforward", damper="relative"))
    flt = plan.command.law._filter
    tau, k, c = flt._tau, 25000.0, 200.0
    edges = [0.0, *plan.reference.breakpoints_s]
    e = tau.before / k
    worst = 0.0
    for lo, hi in itertools.pairwise(edges):
        t = np.linspace(lo, hi, 40)[1:-1]
        sol = solve_ivp(
            lambda tt, ee: (tau(np.array(tt))[0] - k * ee) / c,
            (lo, hi),
            e,
            rtol=1e-12,
            atol=1e-15,
            dense_output=True,
        )
        worst = max(worst, float(np.abs(flt(t)[0] - sol.sol(t).T).max()))
        e = sol.y[:, -1]
    assert worst < 1e-12  # rad; the deflection itself is ~3e-3 rad

"""Two-inertia drives on every engine: MuJoCo's elements, agreement, convergence, feedforward.

Tolerances (each ~2–4× its measurement on this machine, printed by
``python validation/drive_agreement.py``): MuJoCo (RK4, 0.25 ms, cubic control history) against
the adaptive engine (DOP853 with clip events) pointwise 1e-7 m unclipped (measured 2.8e-8 m),
1e-5 m with the clip active (5.4e-6 m: MuJoCo steps across the 17 switches); the batched
switch-aware RK4 (0.5 ms) 1e-9 m unclipped (1.3e-10 m) and 4e-7 m clipped (1.2e-7 m). The
issue's budget for the maxima is 20 µm.
"""

from __future__ import annotations

import functools
import itertools

import mujoco
import numpy as np
import pytest

from agrosim import engines
from agrosim.engines import mujoco_two_inertia as mj2
from agrosim.errors import ScenarioError
from agrosim.physics.dynamics import gravity, mass_matrix
from agrosim.plan import build_plan
from agrosim.scenario import variant
from agrosim.scenario.files import resolve_drive

PRESET = resolve_drive("servo_harmonic")
assert PRESET is not None
SATURATING = PRESET.with_values(torque_limit_nm=(200.0, 250.0, 60.0))
"""Clips on variant III (its unclipped peaks are 320 / 320 / 96 N·m), still holds the arm at
rest (static needs ≤ 70.4 / 16.7 N·m at joints 2 / 3 on Table 1's path)."""
POINTWISE_M = {
    ("mujoco", False): 1e-7,
    ("mujoco", True): 1e-5,
    ("analytic-rk4", False): 1e-9,
    ("analytic-rk4", True): 4e-7,
}
MAXIMA_M = 20e-6
"""The budget for every engine's max |Δp| against the adaptive engine's."""


@functools.cache
def _runs(name: str, saturating: bool) -> dict[str, object]:
    plan = build_plan(variant(name, drive=SATURATING if saturating else PRESET))
    return {e: engines.get(e).simulate(plan) for e in engines.names()}


@pytest.mark.parametrize(
    ("name", "saturating"), [("I", False), ("II", False), ("III", False), ("III", True)]
)
def test_every_engine_agrees_with_the_adaptive_one(name, saturating):
    runs = _runs(name, saturating)
    ref = runs["analytic"]
    assert ref.drive is not None
    switches = ref.settings["switches"]
    assert (switches > 0) == saturating  # the clip really acts, or really does not
    for e in ("mujoco", "analytic-rk4"):
        r = runs[e]
        np.testing.assert_array_equal(r.t, ref.t)
        gap = np.abs(r.error - ref.error).max()
        assert gap < POINTWISE_M[(e, saturating)], (e, gap)
        assert np.abs(r.max_abs_error_m() - ref.max_abs_error_m()).max() < MAXIMA_M
        fractions = np.subtract(
            r.drive_report()["saturated_fraction"], ref.drive_report()["saturated_fraction"]
        )
        # exact switch times (RK4) or counted per 0.25 ms step (MuJoCo, ±1 step per switch)
        assert np.abs(fractions).max() <= (
            1e-6 if e == "analytic-rk4" else switches * 2.5e-4 / ref.duration_s
        )


def test_saturation_costs_accuracy_and_is_reported():
    clipped, free = _runs("III", True)["analytic"], _runs("III", False)["analytic"]
    rep = clipped.drive_report()
    assert min(rep["saturated_fraction"]) > 0.3
    np.testing.assert_allclose(rep["peak_motor_torque_nm"], SATURATING.torque_limit_nm, rtol=1e-12)
    assert clipped.max_norm_error_m() > 5 * free.max_norm_error_m()
    free_rep = free.drive_report()
    assert free_rep["saturated_fraction"] == [0.0, 0.0, 0.0]
    assert all(
        p < lim
        for p, lim in zip(free_rep["peak_motor_torque_nm"], PRESET.torque_limit_nm, strict=True)
    )


def test_switch_aware_rk4_keeps_fourth_order_across_clip_switches():
    """Fixed steps h, h/2, h/4 against the adaptive engine at rtol 1e-12: order ≥ 3.5."""
    plan = build_plan(variant("III", drive=SATURATING))
    ref = engines.get("analytic", rtol=1e-12, atol=1e-14).simulate(plan)
    steps = (1e-3, 5e-4, 2.5e-4)
    errors = [
        np.abs(engines.get("analytic-rk4", timestep_s=h).simulate(plan).error - ref.error).max()
        for h in steps
    ]
    order = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert order > 3.5, (errors, order)


# --- MuJoCo's own elements ------------------------------------------------------------------


def _model_and_state(cubic: bool = False):
    plan = build_plan(variant("III", drive=PRESET))
    from agrosim.engines.mujoco import prepare_model

    return plan, prepare_model(plan, cubic=cubic)


def test_mujoco_model_is_the_arm_file_edited_with_its_own_elements():
    plan, m = _model_and_state()
    assert m.nq == 6 and m.nu == 3 and m.ntendon == 3
    for name in mj2.PAPER_ACTUATORS:
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name) == -1
    qadr, vadr = mj2.addresses(m)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(5)
    for _ in range(20):  # joint-space inertia diag(M(q), B): Spong's reduced model exactly
        q = rng.uniform(-2, 2, 3)
        d.qpos[qadr[:3]], d.qpos[qadr[3:]] = q, rng.uniform(-2, 2, 3)
        mujoco.mj_forward(m, d)
        full = np.zeros((6, 6))
        mujoco.mj_fullM(m, d, full)
        full = full[np.ix_(vadr, vadr)]
        np.testing.assert_allclose(full[:3, :3], mass_matrix(plan.arm, q), atol=1e-9)
        np.testing.assert_allclose(np.diag(full[3:, 3:]), PRESET.rotor_inertia_kgm2, rtol=1e-12)
        np.testing.assert_allclose(full[:3, 3:], 0, atol=1e-12)


def test_mujoco_tendon_is_the_transmission_and_the_clamp_covers_the_kv_part():
    _, m = _model_and_state()
    qadr, vadr = mj2.addresses(m)
    d = mujoco.MjData(m)
    d.qpos[qadr[:3]], d.qpos[qadr[3:]] = [0.1, 0.2, -1.0], [0.1 + 1e-3, 0.2 - 2e-3, -1.0]
    d.qvel[vadr[:3]], d.qvel[vadr[3:]] = [0.5, 0.0, 0.0], [0.0, 0.1, 0.0]
    d.ctrl[:] = d.qpos[qadr[3:]]  # setpoint = θ: the motors give −K_d θ̇ only
    mujoco.mj_forward(m, d)
    e = d.qpos[qadr[3:]] - d.qpos[qadr[:3]]
    ed = d.qvel[vadr[3:]] - d.qvel[vadr[:3]]
    tau_s = PRESET.k * e + PRESET.c_t * ed
    np.testing.assert_allclose(d.qfrc_passive[vadr[3:]], -tau_s, rtol=1e-12)
    np.testing.assert_allclose(
        d.qfrc_passive[vadr[:3]], tau_s - PRESET.c_b * d.qvel[vadr[:3]], rtol=1e-12
    )
    np.testing.assert_allclose(d.actuator_force, -PRESET.kd * d.qvel[vadr[3:]], rtol=1e-12)
    d.qvel[vadr[3:]] = [1.0, -1.0, 1.0]  # K_d θ̇ alone exceeds τ_max: clamped
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(np.abs(d.actuator_force), PRESET.torque_limit_nm, rtol=1e-12)


def test_mujoco_starts_at_rest_in_the_plans_equilibrium():
    plan, m = _model_and_state(cubic=True)
    from agrosim.engines.mujoco import case_controls, case_state

    ctrl, history = case_controls(plan, m.opt.timestep, 4, "cubic")
    d = mujoco.MjData(m)
    mujoco.mj_setState(
        m, d, case_state(m, plan, ctrl[0], history), mujoco.mjtState.mjSTATE_FULLPHYSICS
    )
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.qacc, 0, atol=1e-9)
    # The rest state is Pinocchio's too: the transmission carries its gravity torque.
    from agrosim.model import model_path
    from agrosim.model.pinocchio import gravity as pin_gravity
    from agrosim.model.pinocchio import load_pinocchio

    g_pin = pin_gravity(load_pinocchio(model_path()), plan.q0[None])[0]
    np.testing.assert_allclose(PRESET.k * (plan.motor0 - plan.q0), g_pin, atol=1e-9)
    np.testing.assert_allclose(g_pin, gravity(plan.arm, plan.q0), atol=1e-12)


# --- the feedforward ------------------------------------------------------------------------

FF_RESIDUAL_M = 1e-6
"""The nominal feedforward's residual on variant III, every engine (measured ≤ 2.3e-7 m)."""


@pytest.mark.parametrize(
    ("profile", "ct"), [("smooth-jerk", None), ("scurve", None), ("smooth-jerk", 0.0)]
)
def test_the_nominal_feedforward_follows_the_reference_on_every_engine(profile, ct):
    drive = PRESET if ct is None else PRESET.with_values(transmission_damping_nms_per_rad=ct)
    plan = build_plan(variant("III", drive=drive, profile=profile, compensation="feedforward"))
    none = engines.get("analytic-rk4").simulate(variant("III", drive=drive, profile=profile))
    assert none.max_norm_error_m() > 5e-3
    for name in engines.names():
        r = engines.get(name).simulate(plan)
        assert r.max_norm_error_m() < FF_RESIDUAL_M, (name, r.max_norm_error_m())


def test_saturation_breaks_the_feedforward():
    plan = build_plan(
        variant("III", drive=SATURATING, profile="smooth-jerk", compensation="feedforward")
    )
    r = engines.get("analytic-rk4").simulate(plan)
    assert r.max_norm_error_m() > 1e-2 and min(r.drive_report()["saturated_fraction"]) > 0.2


def test_the_feedforward_needs_a_bounded_jerk():
    from agrosim.errors import DriveError

    with pytest.raises(DriveError, match="use --profile"):
        build_plan(variant("III", drive=PRESET, compensation="feedforward"))
    rigid = PRESET.with_values(transmission_damping_nms_per_rad=0.0)
    with pytest.raises(DriveError, match="q⁗"):
        build_plan(variant("III", drive=rigid, profile="scurve", compensation="feedforward"))


def test_the_feedforward_is_pinocchios_inverse_dynamics_along_the_reference(arm):
    """Link torque M q̈ + h + G of the jets against ``pinocchio.rnea``, and its rate against
    central differences of ``rnea`` (δ = 1e-4 s; their O(δ²) error is the tolerance)."""
    import pinocchio as pin

    from agrosim.model import model_path
    from agrosim.model.pinocchio import load_pinocchio

    plan = build_plan(
        variant("III", drive=PRESET, profile="smooth-jerk", compensation="feedforward")
    )
    law = plan.command.law.inversion
    model = load_pinocchio(model_path())
    data = model.createData()
    bps = np.array([0.0, *plan.reference.breakpoints_s])
    t = np.linspace(0.0, plan.duration_s, 601)[1:-1]
    t = t[np.min(np.abs(t[:, None] - bps[None, :]), axis=1) > 3e-4]

    def rnea(tt):
        d = plan.reference.jet(arm, tt, 2).derivatives()
        return np.array([pin.rnea(model, data, *x) for x in zip(d[0], d[1], d[2], strict=True)])

    tau = law.link_torque(t)
    ref = rnea(t)
    assert np.abs(tau - ref).max() < 1e-11 * np.abs(ref).max()
    delta = 1e-4
    fd = (rnea(t + delta) - rnea(t - delta)) / (2 * delta)
    _, _, _, _, tsd, _ = law._torques(t)
    rate = tsd - PRESET.c_b * plan.reference.jet(arm, t, 2).derivatives()[2]
    assert np.abs(rate - fd).max() < 1e-5 * np.abs(fd).max()


# --- link-side feedback ---------------------------------------------------------------------


def test_link_feedback_runs_exactly_on_the_analytic_engines_and_mujoco_says_why_not():
    s = variant(
        "III",
        drive=PRESET,
        profile="smooth-jerk",
        compensation="feedback",
        controller_stiffness_scale=0.9,
    )
    plan = build_plan(s)
    a = engines.get("analytic").simulate(plan)
    r = engines.get("analytic-rk4").simulate(plan)
    assert np.abs(a.error - r.error).max() < 1e-9
    ff = engines.get("analytic-rk4").simulate(
        build_plan(
            variant(
                "III",
                drive=PRESET,
                profile="smooth-jerk",
                compensation="feedforward",
                controller_stiffness_scale=0.9,
            )
        )
    )
    assert r.max_norm_error_m() < 0.5 * ff.max_norm_error_m()  # the feedback takes some back
    with pytest.raises(ScenarioError, match="MuJoCo cannot realise link-side feedback"):
        engines.get("mujoco").simulate(plan)


# --- the paper's drive as the limit ----------------------------------------------------------


@pytest.mark.parametrize("reading", ["absolute", "relative"])
def test_the_gap_to_the_paper_model_shrinks_like_one_over_kp(reading):
    from agrosim.studies.drives import limit_study

    rows = limit_study(readings=(reading,), scales=(1.0, 3.0, 10.0, 30.0))
    gaps = [r["gap_m"] for r in rows]
    assert all(a > b for a, b in itertools.pairwise(gaps)), gaps
    products = [r["gap_m"] * r["motor_kp_nm_per_rad"] for r in rows]
    assert max(products) / min(products) < (1.35 if reading == "relative" else 1.1), products


def test_the_limit_studys_stiff_runs_agree_with_an_implicit_adaptive_solver():
    """At s = 30 (K_p = 2.9e6 N·m/rad, B = 0.2 kg·m²) DOP853 is step-bound; LSODA is not."""
    from agrosim.physics.two_inertia import paper_limit_drive
    from agrosim.studies.drives import LIMIT_TAIL_S, limit_study

    (row,) = limit_study(readings=("absolute",), scales=(30.0,))
    arm = build_plan(variant("I")).nominal
    drive = paper_limit_drive(arm, "absolute", 30.0, float(PRESET.B[0]), float(PRESET.kp[0]))
    case = variant("III", drive=drive, tail_s=LIMIT_TAIL_S)
    lsoda = engines.get("analytic", method="LSODA").simulate(case)
    rk4 = engines.get("analytic-rk4").simulate(case)  # its step refined for the stiff loop
    assert np.abs(lsoda.error - rk4.error).max() < 1e-9
    paper = engines.get("analytic").simulate(variant("III", tail_s=LIMIT_TAIL_S))
    assert abs(np.abs(lsoda.error - paper.error).max() - row["gap_m"]) < 1e-9


# --- the command's forms ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kw", "scheme"),
    [
        ({}, "midpoint"),
        ({"compensation": "feedforward"}, "mean"),
        ({"drive": PRESET}, "cubic"),
        ({"drive": PRESET, "profile": "smooth-jerk", "compensation": "feedforward"}, "cubic"),
        ({"drive": PRESET, "profile": "scurve", "compensation": "feedforward"}, "mean"),
    ],
)
def test_mujoco_chooses_its_control_timing_from_the_drive_and_the_commands_jumps(kw, scheme):
    plan = build_plan(variant("III", **kw))
    assert engines.get("mujoco").control_scheme(plan) == scheme  # type: ignore[attr-defined]


@pytest.mark.parametrize(
    "kw",
    [
        {"compensation": "feedforward", "damper": "relative"},
        {"drive": PRESET, "profile": "smooth-jerk", "compensation": "feedback"},
    ],
)
def test_the_adaptive_engines_interpolant_is_the_command_to_rounding(kw):
    plan = build_plan(variant("III", **kw))
    cmd = plan.command
    lo, hi = cmd.breakpoints_s[0], cmd.breakpoints_s[1]
    f = cmd.interpolant(lo, hi)
    t = np.linspace(lo, hi, 301)[1:-1]
    exact = cmd.values(t)
    got = np.array([f(x) for x in t])
    scale = np.abs(exact).max(axis=0)
    assert (np.abs(got - exact).max(axis=0) / scale).max() < 1e-11


def test_the_feedforward_is_sampled_through_its_chebyshev_cells_to_1e_8():
    plan = build_plan(
        variant("III", drive=PRESET, profile="smooth-jerk", compensation="feedforward")
    )
    inv = plan.command.law.inversion
    t = np.random.default_rng(3).uniform(0, plan.duration_s, 2000)
    fast, exact = inv.channels(t), inv._exact(t)
    scale = np.abs(exact).max(axis=0)
    assert (np.abs(fast - exact).max(axis=0) / scale).max() < 1e-8

"""Input shaping: closed forms, EI's constraints, published insensitivities, V against a simulated
oscillator, the shaped time law, plans and engines, the arm's measured residual vibration, the
planner's entry point and the command line."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.signal import lsim

from agrosim import build_plan, engines, variant
from agrosim.choices import SHAPER, compensation_label, shaper_kinds, split_compensation
from agrosim.control.schedule import schedule_time_s, shape_reference
from agrosim.control.shaping import (
    Shaper,
    design_shaper,
    ei_closed_form,
    ei_shaper,
    ei_zero_frequencies,
    insensitivity_band,
    residual_vibration,
    sensitivity_curve,
    zv_shaper,
    zvd_shaper,
)
from agrosim.errors import ScenarioError
from agrosim.physics.modes import paper_drive_modes, two_inertia_modes
from agrosim.scenario.path import ShapedProfile, SinusoidalProfile, TrapezoidalProfile
from agrosim.studies.damped_sines import fit_damped_sines
from agrosim.studies.shaping import shaping_study

F = 8.796  # the arm's end-pose mode 1 [Hz]
Z = 0.2213


# --- the shapers' theory -------------------------------------------------------------------------


@pytest.mark.parametrize("zeta", [0.0, 0.05, Z, 0.5])
def test_zv_zvd_damped_closed_forms(zeta):
    K = np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2))
    Td = 1 / (F * np.sqrt(1 - zeta**2))
    zv, zvd = zv_shaper(F, zeta), zvd_shaper(F, zeta)
    np.testing.assert_allclose(zv.amplitudes, np.array([1, K]) / (1 + K), rtol=1e-14)
    np.testing.assert_allclose(zv.times_s, [0, Td / 2], rtol=1e-14)
    np.testing.assert_allclose(
        zvd.amplitudes, np.array([1, 2 * K, K * K]) / (1 + K) ** 2, rtol=1e-14
    )
    np.testing.assert_allclose(zvd.times_s, [0, Td / 2, Td], rtol=1e-14)
    # their defining constraints: V = 0 (ZV, ZVD) and ∂V/∂ω = 0 (ZVD) at the design mode
    assert residual_vibration(zv, F, zeta) < 1e-14
    assert residual_vibration(zvd, F, zeta) < 1e-14
    h = 1e-6 * F
    dV = (residual_vibration(zvd, F + h, zeta) - residual_vibration(zvd, F - h, zeta)) / (2 * h)
    assert abs(dV) < 1e-8  # V ~ (δω)² at a double zero: the central difference is ~h


def test_ei_undamped_is_the_published_closed_form():
    # Singhose et al. 1994: A = [(1+V)/4, (1−V)/2, (1+V)/4], t = [0, T/2, T], V = 0.05.
    num, ref = ei_shaper(F, 0.0, 0.05), ei_closed_form(F, 0.05)
    np.testing.assert_allclose(num.amplitudes, ref.amplitudes, rtol=1e-10)
    np.testing.assert_allclose(num.times_s, ref.times_s, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(ref.amplitudes, [0.2625, 0.475, 0.2625], rtol=1e-15)


@pytest.mark.parametrize("zeta", [0.0, 0.1, Z, 0.3, 0.5])
def test_ei_meets_its_defining_constraints(zeta):
    sh = ei_shaper(F, zeta, 0.05)
    assert sum(sh.amplitudes) == pytest.approx(1.0, abs=1e-14)
    assert residual_vibration(sh, F, zeta) == pytest.approx(0.05, abs=1e-10)
    h = 1e-5 * F
    dV = (residual_vibration(sh, F + h, zeta) - residual_vibration(sh, F - h, zeta)) / (2 * h)
    assert abs(dV) * F < 1e-7  # the hump's top sits at the design frequency
    lo, hi = ei_zero_frequencies(zeta, 0.05)
    assert lo < 1 < hi
    assert residual_vibration(sh, F * lo, zeta) < 1e-9
    assert residual_vibration(sh, F * hi, zeta) < 1e-9


def test_ei_does_not_depend_on_the_history_of_its_cache():
    # The solver warm-starts from a neighbouring ζ's solution: the shaper must be the same.
    a = ei_shaper(F, 0.2)
    for z in np.linspace(0.15, 0.25, 11):
        ei_shaper(F, float(z))
    b = ei_shaper(F, 0.2001)
    c = ei_shaper(F, 0.2)
    np.testing.assert_allclose(a.times_s, c.times_s, rtol=1e-12)
    assert b.times_s != a.times_s


def test_ei_refuses_heavy_damping():
    with pytest.raises(ScenarioError, match="use zv or zvd"):
        ei_shaper(F, 0.8)


def band_pct(sh: Shaper, zeta: float) -> tuple[float, float]:
    lo, hi = insensitivity_band(sh, F, zeta, 0.05)
    return 100 * lo, 100 * hi


def test_published_insensitivities_undamped():
    # At 5 % vibration: ZV ±3.2 % (V = |cos(πr/2)|), ZVD ±14.4 % (cos²), EI ±20 % (I = 0.40).
    zv, zvd, ei = (band_pct(s(F), 0.0) for s in (zv_shaper, zvd_shaper, ei_shaper))
    r_zv = 100 * (1 - 2 / np.pi * np.arccos(0.05))
    r_zvd = 100 * (1 - 2 / np.pi * np.arccos(np.sqrt(0.05)))
    np.testing.assert_allclose(zv, (-r_zv, r_zv), atol=1e-6)
    np.testing.assert_allclose(zvd, (-r_zvd, r_zvd), atol=1e-6)
    assert ei[1] - ei[0] == pytest.approx(40.0, abs=0.1)
    assert ei[0] == pytest.approx(-ei[1], abs=1e-6)


def test_insensitivities_widen_with_damping():
    # ζ = 0.22 widens and skews every band; the order ZV < ZVD < EI stays.
    zv, zvd, ei = (band_pct(s(F, Z), Z) for s in (zv_shaper, zvd_shaper, ei_shaper))
    w = [b[1] - b[0] for b in (zv, zvd, ei)]
    assert w[0] < w[1] < w[2]
    assert 5 < w[0] < 15 and 30 < w[1] < 60 and 40 < w[2] < 80
    assert sensitivity_curve(zvd_shaper(F, Z), F, Z, [zvd[1] / 100])[0] == pytest.approx(0.05)


@pytest.mark.parametrize("zeta", [0.0, Z])
def test_delays_are_half_one_and_one_damped_period(zeta):
    Td = 1 / (F * np.sqrt(1 - zeta**2))
    assert zv_shaper(F, zeta).delay_s / Td == pytest.approx(0.5, rel=1e-14)
    assert zvd_shaper(F, zeta).delay_s / Td == pytest.approx(1.0, rel=1e-14)
    assert ei_shaper(F, zeta).delay_s / Td == pytest.approx(1.0, abs=1e-12 if zeta == 0 else 0.02)


def test_two_mode_shapers_cancel_both_modes_and_multiply_their_v():
    modes = paper_drive_modes(*_end_pose())
    for kind, single in (("zv2", zv_shaper), ("zvd2", zvd_shaper)):
        sh = design_shaper(kind, modes)  # type: ignore[arg-type]
        one, two = (single(m.f_n_hz, m.zeta) for m in modes[:2])
        for m in modes[:2]:
            assert residual_vibration(sh, m.f_n_hz, m.zeta) < 1e-14
        assert sh.delay_s == pytest.approx(one.delay_s + two.delay_s, rel=1e-14)
        f = np.linspace(5, 25, 50)
        np.testing.assert_allclose(
            residual_vibration(sh, f, 0.1),
            residual_vibration(one, f, 0.1) * residual_vibration(two, f, 0.1),
            rtol=1e-10,
            atol=1e-15,
        )
    assert len(zv_shaper(F, Z).convolve(zv_shaper(F, Z)).amplitudes) == 3  # equal times merged


@pytest.mark.parametrize("kind", ["zv", "zvd", "ei"])
def test_residual_vibration_against_a_simulated_oscillator(kind):
    # Singer & Seering's V is the shaped residual over that of one unit step at the last impulse.
    # ω²/(s² + 2ζωs + ω²) driven by an unshaped and a shaped step (lsim, zero-order hold: exact
    # for steps on its grid), the residual rings fitted 1 … 1.5 s after each command's last
    # step, at a 15 % frequency error: their ratio is V to 1e-5 (fit and lsim rounding).
    f_design, zeta = 5.0, 0.1
    w = 2 * np.pi * 1.15 * f_design
    sh = design_shaper(kind, paper_like_modes(f_design, zeta))  # type: ignore[arg-type]
    dt = 5e-4
    t = np.arange(0.0, 1.6, dt)
    sh = Shaper(sh.amplitudes, tuple(np.round(np.array(sh.times_s) / dt) * dt), sh.name)
    u = sum(a * (t >= ti - 1e-12) for a, ti in zip(sh.amplitudes, sh.times_s, strict=True))
    sys_ = ([w * w], [1, 2 * zeta * w, w * w])
    y0 = lsim(sys_, (t >= 0).astype(float), t, interp=False)[1] - 1
    y1 = lsim(sys_, u, t, interp=False)[1] - 1
    win = (t >= 1.0) & (t < 1.5)
    a0 = fit_damped_sines(t[win], y0[win], 1, offset=False, t0_s=1.0).modes[0].amplitude_norm
    a1 = fit_damped_sines(t[win], y1[win], 1, offset=False, t0_s=1.0 + sh.delay_s)
    ratio = a1.modes[0].amplitude_norm / a0
    assert ratio == pytest.approx(float(residual_vibration(sh, w / (2 * np.pi), zeta)), rel=1e-5)


def paper_like_modes(f_n_hz: float, zeta: float):
    """A one-mode tuple of :class:`Mode` with natural frequency f_n and ratio ζ."""
    from agrosim.physics.modes import quadratic_modes

    w = 2 * np.pi * f_n_hz
    return quadratic_modes([[1.0]], [[2 * zeta * w]], [[w * w]])


def test_bad_shapers_are_refused():
    with pytest.raises(ScenarioError, match="sum to 1"):
        Shaper((0.5, 0.4), (0.0, 0.1))
    with pytest.raises(ScenarioError, match="start at 0"):
        Shaper((0.5, 0.5), (0.1, 0.2))
    with pytest.raises(ScenarioError, match="ζ"):
        zv_shaper(F, 1.0)
    with pytest.raises(ScenarioError, match="unknown"):
        design_shaper("zvdd", paper_like_modes(F, Z))  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match="2 oscillating"):
        design_shaper("zv2", paper_like_modes(F, Z))


# --- the shaped time law -------------------------------------------------------------------------

BASE = TrapezoidalProfile(variant("III").path.length_m, 3.710, 18.551)


@pytest.mark.parametrize("base", [BASE, SinusoidalProfile(1.0, 1.0, 5.0)], ids=["trap", "sine"])
def test_shaped_profile_is_the_weighted_sum_and_keeps_the_limits(base):
    sh = zvd_shaper(F, Z)
    prof = ShapedProfile(base, sh.amplitudes, sh.times_s)
    T = base.duration_s + sh.delay_s
    assert prof.duration_s == pytest.approx(T, rel=1e-15)
    t = np.linspace(-0.1, T + 0.2, 4001)
    s, sd, sdd = prof.evaluate(t)
    parts = [base.evaluate(t - ti) for ti in sh.times_s]
    for j, x in enumerate((s, sd, sdd)):
        want = sum(a * p[j] for a, p in zip(sh.amplitudes, parts, strict=True))
        np.testing.assert_allclose(x, want, atol=1e-15)
    np.testing.assert_allclose(s[t >= T], base.length_m, rtol=1e-14)
    np.testing.assert_allclose(s[t <= 0], 0.0, atol=0)
    assert np.all(np.diff(s) >= -1e-15)  # positive impulses: never backwards
    assert sd.max() <= base.vmax_mps * (1 + 1e-12)  # a convex combination keeps the limits
    assert np.abs(sdd).max() <= base.amax_mps2 * (1 + 1e-12)
    h = 1e-7  # ṡ is the derivative of s (central differences, O(h²))
    tt = np.linspace(0.01, T - 0.01, 97)
    num = (prof.evaluate(tt + h)[0] - prof.evaluate(tt - h)[0]) / (2 * h)
    np.testing.assert_allclose(num, prof.evaluate(tt)[1], atol=1e-6)


def test_shaped_breakpoints_are_where_the_acceleration_jumps():
    sh = zv_shaper(F, Z)
    prof = ShapedProfile(BASE, sh.amplitudes, sh.times_s)
    bp = prof.breakpoints_s
    ta, tb, T = BASE.breakpoints_s
    expect = sorted({x + ti for x in (0.0, ta, tb, T) for ti in sh.times_s} - {0.0})
    np.testing.assert_allclose(bp, expect, rtol=1e-15)
    for lo, hi in itertools.pairwise([0.0, *bp]):  # constant in between
        a = prof.evaluate(np.linspace(lo + 1e-9, hi - 1e-9, 7))[2]
        np.testing.assert_allclose(a, a[0], atol=1e-9)
    for b in bp:  # and a jump at each
        assert abs(prof.evaluate(np.array(b + 1e-9))[2] - prof.evaluate(np.array(b - 1e-9))[2]) > 1


def test_shaped_reference_stays_on_the_line():
    # p(s) = p0 + s u is affine, so p(s_sh(t)) = Σ A_i p(s(t − t_i)) lies on the segment.
    ref = variant("III").motion
    sh = ei_shaper(F, Z)
    shaped = ref.shaped(sh.amplitudes, sh.times_s)
    t = np.linspace(0.0, shaped.duration_s, 501)
    p = shaped.path.evaluate(t)[0]
    parts = [ref.path.evaluate(t - ti)[0] for ti in sh.times_s]
    np.testing.assert_allclose(
        p, sum(a * q for a, q in zip(sh.amplitudes, parts, strict=True)), atol=1e-14
    )
    assert np.abs(np.cross(p - np.asarray(ref.path.start_m), ref.path.direction)).max() < 1e-14


# --- scenarios, plans, engines -------------------------------------------------------------------


def test_shorthand_and_labels():
    assert split_compensation("shaped") == ("none", "zvd")
    assert split_compensation("shaped:ei") == ("none", "ei")
    assert split_compensation("feedforward+shaped:zv2") == ("feedforward", "zv2")
    assert split_compensation("feedback") == ("feedback", None)
    for bad in ("shaped:zx", "feedforward+zvd", "shape", "static+shaped:none"):
        with pytest.raises(ScenarioError, match="unknown"):
            split_compensation(bad)
    s = variant("III", compensation="feedforward+shaped:ei")
    assert (s.compensation, s.shaper) == ("feedforward", "ei")
    assert s.compensation_label == "feedforward+shaped:ei"
    assert variant("III", shaper="zv").compensation_label == compensation_label("none", "zv")
    with pytest.raises(ScenarioError, match="two shapers"):
        variant("III", compensation="shaped:zv", shaper="ei")


def test_plan_carries_the_shaper_and_the_longer_motion(arm):
    plain = build_plan(variant("III"))
    for kind in shaper_kinds():
        plan = build_plan(variant("III", shaper=kind))
        assert plan.shaper is not None
        assert plan.duration_s == pytest.approx(plain.duration_s + plan.shaper.delay_s, rel=1e-14)
        np.testing.assert_allclose(plan.q0, plain.q0, atol=0)  # same rest state
        assert plan.drive_settings()["shaper"]["name"] == kind
    assert plain.shaper is None and "shaper" not in plain.drive_settings()
    # the shaper is designed on the controller's model: a stiffness error moves it
    a = build_plan(variant("III", shaper="zv")).shaper
    b = build_plan(variant("III", shaper="zv", controller_stiffness_scale=1.21)).shaper
    assert a is not None and b is not None
    assert a.delay_s / b.delay_s == pytest.approx(1.1, rel=0.01)


def test_every_engine_runs_a_shaped_plan_alike():
    # One shaped feedforward plan on all three engines: the pointwise error of Δp within the
    # engines' agreement on unshaped runs (2 µm, tests/test_engines.py).
    plan = build_plan(variant("III", compensation="shaped:zvd"))
    runs = {name: engines.get(name).simulate(plan) for name in engines.names()}
    ref = runs["analytic"].error
    for name, r in runs.items():
        assert r.duration_s == plan.duration_s
        assert np.abs(r.error - ref).max() < 2e-6, name


def test_schedule_times():
    ref = variant("III").motion
    _, tb, T = ref.breakpoints_s
    assert schedule_time_s(ref, "end") == T
    assert schedule_time_s(ref, "start") == 0.0
    assert schedule_time_s(ref, "mid-braking") == pytest.approx(0.5 * (tb + T))


def _end_pose():
    from agrosim.model import load_parameters
    from agrosim.physics.kinematics import inverse

    arm = load_parameters()
    return arm, inverse(arm, np.array(variant("III").end_m))


def test_a_planner_can_shape_any_reference_on_its_own_modes():
    # The pick-cycle planner's entry point: a reference, an arm and drive, a kind; or modes of
    # its own drive model (here the two-inertia drive's), on which the shaper is then designed.
    arm, q_end = _end_pose()
    ref = variant("II").motion
    k, c = np.array(arm.stiffness_nm_per_rad), np.array(arm.damping_nms_per_rad)
    shaped, sh = shape_reference(ref, arm, k, c, "zvd")
    end = paper_drive_modes(arm, q_end, k, c)
    assert residual_vibration(sh, end[0].f_n_hz, end[0].zeta) < 1e-14
    assert shaped.duration_s == pytest.approx(ref.duration_s + sh.delay_s)
    assert shaped.branch == ref.branch and shaped.path.end_m == ref.path.end_m
    motor = two_inertia_modes(arm, q_end, 1.5, k, 200.0, 0.0, 5e4, 600.0)
    _, sh2 = shape_reference(ref, arm, k, c, "zv", modes=motor)
    assert residual_vibration(sh2, motor[0].f_n_hz, motor[0].zeta) < 1e-14
    assert sh2.delay_s > sh.delay_s / 2  # the motor lowers the first mode


# --- the arm's residual vibration after braking --------------------------------------------------


@pytest.fixture(scope="module")
def study():
    return shaping_study(errors=(-0.2, 0.0, 0.2))


def test_shapers_cut_the_ring_by_their_theoretical_factors(study):
    # Variant III, shapers designed on the end pose. Each mode's ring amplitude after the motion
    # over the unshaped run's against Singer & Seering's V at the true end-pose modes. Modes 2
    # and 3 (never the design mode of a one-mode shaper): within 5 % of V + 0.002 (measured
    # ≤ 2 %). Mode 1: within 0.025 absolute — where theory is 0 a floor of ≤ 0.02 is measured,
    # since the lowest mode drifts from 9.6 to 8.8 Hz during braking (the report says so).
    for r in study.nominal[1:]:
        assert abs(r.measured[0] - r.theory[0]) <= 0.025, r.label
        for t, m in zip(r.theory[1:], r.measured[1:], strict=True):
            assert abs(m - t) <= 0.05 * t + 0.002, r.label
    ring = {r.label: r.ring_ratio for r in study.nominal}
    assert ring["shaped:zvd"] < ring["shaped:zv"] < 0.1
    assert ring["shaped:zvd2"] < 0.01 < ring["shaped:zvd"]
    assert all(r.settled_s < study.nominal[0].settled_s for r in study.nominal[1:])


def test_robustness_tracks_theory_and_the_feedforward_degrades(study):
    # With the controller's frequency 20 % off, each shaper's mode-1 V measured within 0.03 of
    # its theory; ZVD and EI stay within 7 % of the unshaped ring, ZV does not; the feedforward,
    # perfect with the right model, loses more than half its advantage.
    for name, runs in study.robustness.items():
        for r in runs:
            if name != "feedforward":
                assert abs(r.measured[0] - r.theory[0]) <= 0.03, (name, r.design_error)
    zv, zvd, ei = (study.robustness[k] for k in ("zv", "zvd", "ei"))
    assert max(r.measured[0] for r in zvd + ei) < 0.07 < min(zv[0].measured[0], zv[2].measured[0])
    ff = study.robustness["feedforward"]
    assert ff[1].ring_ratio < 0.01 and min(ff[0].ring_ratio, ff[2].ring_ratio) > 0.3


def test_shaping_on_top_of_a_wrong_feedforward(study):
    # The combination, reported either way; here: every shaper cuts the wrong feedforward's ring
    # at least fivefold and never makes its motion error worse.
    alone, shaped = study.combination[0], study.combination[1:]
    assert alone.label == "feedforward"
    for r in shaped:
        assert r.ring_m < alone.ring_m / 5 and r.max_motion_m <= alone.max_motion_m


def test_mujoco_measures_the_same_ring():
    # The study's engine against MuJoCo on a shaped run: the tail's mode amplitudes to 1e-4.
    from agrosim.studies.ringing import fit_ring, project_ring

    plan = build_plan(variant("III", shaper="zv"))
    base = fit_ring(engines.get("analytic-rk4").simulate(build_plan(variant("III"))))
    poles = [(m.frequency_hz, m.decay_per_s) for m in base.modes]
    a = project_ring(engines.get("analytic-rk4").simulate(plan), poles)[0]
    b = project_ring(engines.get("mujoco").simulate(plan), poles)[0]
    np.testing.assert_allclose(a, b, rtol=1e-4)


# --- the command line ----------------------------------------------------------------------------


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "agrosim.cli", *args], capture_output=True, text=True, check=False
    )


def test_simulate_shaped_writes_the_shaper_into_its_summary(tmp_path):
    out = tmp_path / "run"
    r = run(
        "simulate",
        "--variant",
        "III",
        "--compensation",
        "feedforward+shaped:ei",
        "--engine",
        "analytic-rk4",
        "--out",
        str(out),
    )
    assert r.returncode == 0, r.stderr
    assert "compensation feedforward+shaped:ei (EI on the end pose's modes" in r.stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["scenario"]["shaper"] == "ei" and s["scenario"]["compensation"] == "feedforward"
    T = variant("III").duration_s
    assert s["duration_s"] == pytest.approx(T + s["settings"]["shaper"]["delay_s"], rel=1e-12)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--compensation", "shaped:zx"], "compensation = 'shaped:zx' is unknown"),
        (["--shaper", "zvdd"], "invalid choice: 'zvdd'"),
        (["--compensation", "shaped:zv", "--shaper", "ei"], "name two shapers"),
        (["--shaper", "ei", "--damping-coefficient", "600"], "use zv or zvd"),
        (["--shaper", "zv", "--damping-coefficient", "2000"], "needs 1 oscillating mode"),
    ],
)
def test_bad_shaping_input_is_one_line_exit_2(args, needle):
    r = run("simulate", "--variant", "III", "--engine", "analytic-rk4", *args)
    assert r.returncode == 2, r.stdout
    assert needle in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_sweep_crosses_compensations_and_shapers(tmp_path):
    import csv

    out = tmp_path / "sw"
    r = run(
        "sweep",
        "--vmax",
        "3.71",
        "--amax-ratio",
        "5",
        "--engine",
        "analytic-rk4",
        "--compensation",
        "none",
        "feedforward",
        "--shaper",
        "none",
        "zvd",
        "--tail",
        "0.2",
        "--out",
        str(out),
        "--quiet",
    )
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert {(x["compensation"], x["shaper"]) for x in rows} == {
        (c, s) for c in ("none", "feedforward") for s in ("none", "zvd")
    }
    zvd = [x for x in rows if x["shaper"] == "zvd"]
    assert all(float(x["duration_s"]) > 0.7 for x in zvd)
    assert SHAPER.default == "none"

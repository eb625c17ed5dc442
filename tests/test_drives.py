"""The two-inertia drive: parameters, drive files, the rest state, and the exact jets."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from agrosim.errors import DriveError
from agrosim.model import DRIVES_DIR, drive_preset_path
from agrosim.physics.dynamics import gravity, inverse_dynamics
from agrosim.physics.equilibrium import TOLERANCE_NM, two_inertia_equilibrium
from agrosim.physics.jets import Jet, sin_cos
from agrosim.physics.kinematics import joint_motion
from agrosim.physics.two_inertia import DRIVE_KEYS, TwoInertiaDrive, rhs
from agrosim.scenario import variant
from agrosim.scenario.files import load_drive, resolve_drive

GOOD = dict(
    rotor_inertia_kgm2=6.1,
    stiffness_nm_per_rad=25000,
    transmission_damping_nms_per_rad=200,
    bearing_damping_nms_per_rad=[10.5, 10.5, 6.1],
    motor_kp_nm_per_rad=9.6e4,
    motor_kd_nms_per_rad=1500,
    torque_limit_nm=[333, 333, 157],
    speed_limit_rad_per_s=5.0,
)


@pytest.fixture(scope="module")
def preset() -> TwoInertiaDrive:
    return resolve_drive("servo_harmonic")  # type: ignore[return-value]


def test_scalars_broadcast_and_lists_are_kept():
    d = TwoInertiaDrive(**GOOD)
    assert d.rotor_inertia_kgm2 == (6.1, 6.1, 6.1)
    assert d.bearing_damping_nms_per_rad == (10.5, 10.5, 6.1)
    assert all(isinstance(x, float) for x in d.stiffness_nm_per_rad)
    assert d.with_values(stiffness_nm_per_rad=1.0).stiffness_nm_per_rad == (1.0,) * 3


def test_zero_is_allowed_for_the_dampings_and_kd_only():
    zero = {k: 0 for k in GOOD if "damping" in k or "kd" in k}
    TwoInertiaDrive(**{**GOOD, **zero})
    for key in set(GOOD) - set(zero):
        with pytest.raises(DriveError, match=key):
            TwoInertiaDrive(**{**GOOD, key: 0})


@pytest.mark.parametrize(
    "value", [-1.0, math.nan, math.inf, True, "5", [1.0, 2.0], [1.0, 2.0, 3.0, 4.0], [1, "a", 2]]
)
def test_invalid_values_give_one_line_errors_naming_the_field(value):
    with pytest.raises(DriveError) as exc:
        TwoInertiaDrive(**{**GOOD, "motor_kd_nms_per_rad": value})
    assert "motor_kd_nms_per_rad" in str(exc.value) and "\n" not in str(exc.value)


def _toml(table: dict) -> str:
    lines = ["[drive]"]
    for k, v in table.items():
        lines.append(f'{k} = "{v}"' if isinstance(v, str) else f"{k} = {v!r}")
    return "\n".join(lines) + "\n"


def test_the_preset_is_package_data_linked_from_models(preset):
    from pathlib import Path

    linked = Path(__file__).resolve().parents[1] / "models" / "drives"
    assert linked.is_symlink() and linked.resolve() == DRIVES_DIR.resolve()
    assert drive_preset_path("servo_harmonic").is_file()
    assert load_drive(linked / "servo_harmonic.toml") == preset
    assert preset.torque_limit_nm == (333.0, 333.0, 157.0)
    assert resolve_drive("paper") is None


def test_round_trip_through_a_file(tmp_path, preset):
    p = tmp_path / "d.toml"
    p.write_text(_toml(preset.to_dict()))
    assert load_drive(p) == preset


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda t: {**t, "colour": "red"}, "unknown key"),
        (lambda t: {k: v for k, v in t.items() if k != "stiffness_nm_per_rad"}, "misses key"),
        (lambda t: {**t, "model": "rigid"}, "model = 'rigid' is unknown"),
        (lambda t: {**t, "torque_limit_nm": [1.0, 2.0]}, "torque_limit_nm"),
    ],
)
def test_bad_tables_are_one_line_errors_naming_the_file(tmp_path, preset, edit, match):
    table = {"model": "two-inertia", **{k: list(getattr(preset, k)) for k in DRIVE_KEYS}}
    p = tmp_path / "d.toml"
    p.write_text(_toml(edit(table)))
    with pytest.raises(DriveError, match=match) as exc:
        load_drive(p)
    assert "\n" not in str(exc.value) and str(p) in str(exc.value)


def test_unreadable_files_are_one_line_errors(tmp_path):
    p = tmp_path / "latin1.toml"
    p.write_bytes('[drive]\nmodel = "two-inertia" # caf\xe9\n'.encode("latin-1"))
    cases = [
        (p, "not UTF-8"),
        (tmp_path / "nope.toml", "is not 'paper', a preset"),
        (tmp_path, "is a folder"),
    ]
    bad = {"not valid TOML": "[drive\n", "unknown key": "[drive]\n[other]\n", "no \\[drive": "\n"}
    for i, (match, text) in enumerate(bad.items()):
        f = tmp_path / f"bad{i}.toml"
        f.write_text(text)
        cases.append((f, match))
    for path, match in cases:
        with pytest.raises(DriveError, match=match) as exc:
            resolve_drive(path)
        assert "\n" not in str(exc.value)


def _rest(arm, drive, **kw):
    from agrosim.plan import build_plan

    plan = build_plan(variant("III", drive=drive, **kw))
    rest = plan.command.values_at_rest()
    return plan, rest


def test_the_rest_state_balances_and_does_not_move(arm, preset):
    plan, rest = _rest(arm, preset)
    eq = two_inertia_equilibrium(plan.arm, preset, rest[0:3], rest[6:9])
    assert eq.residual_nm < TOLERANCE_NM
    np.testing.assert_allclose(rhs(plan.arm, preset, eq.state, rest), 0, atol=1e-9)
    # Both springs sag: the transmission by G/k, the motor loop by G/K_p (> 0.1 mrad at joint 2).
    assert eq.theta[1] - eq.q[1] > 1e-3 and rest[1] - eq.theta[1] > 1e-4
    np.testing.assert_allclose(preset.k * (eq.theta - eq.q), gravity(plan.arm, eq.q), atol=1e-10)


def test_static_compensation_puts_the_link_on_its_reference_at_rest(arm, preset):
    plan, _ = _rest(arm, preset, compensation="static")
    q_ref = plan.reference.at(arm, np.zeros(1))[1][0]
    np.testing.assert_allclose(plan.q0, q_ref, atol=1e-12)


def test_a_torque_limit_below_the_static_need_is_one_clear_line(arm, preset):
    from agrosim.plan import build_plan

    weak = preset.with_values(torque_limit_nm=[333, 50, 157])
    with pytest.raises(DriveError) as exc:
        build_plan(variant("III", drive=weak))
    msg = str(exc.value)
    assert "joint 2" in msg and "above its torque limit 50 N·m" in msg and "\n" not in msg


def test_a_very_stiff_motor_loop_stops_at_rounding(arm, preset):
    stiff = preset.with_values(motor_kp_nm_per_rad=1e10)
    _, rest = _rest(arm, preset)
    eq = two_inertia_equilibrium(arm, stiff, rest[0:3], rest[6:9])
    assert eq.residual_nm < 1e10 * 4e-16 * 4  # K_p·|q|·ε: the attainable floor


# --- jets ---------------------------------------------------------------------------------------


def test_jet_sin_cos_of_a_line_is_its_taylor_series():
    t0, w = 0.3, 2.0
    s, c = sin_cos(Jet(np.array([w * t0, w, 0, 0, 0, 0])))
    expected = [np.sin(w * t0 + k * np.pi / 2) * w**k for k in range(6)]
    np.testing.assert_allclose(s.derivatives(), expected, rtol=1e-13)
    np.testing.assert_allclose((s * s + c * c).c, [1, 0, 0, 0, 0, 0], atol=1e-14)


@pytest.mark.parametrize("profile", ["trapezoid", "sine", "scurve", "smooth-jerk"])
def test_jet_orders_0_to_2_are_the_ik_of_eqs_7_to_9(arm, profile):
    s = variant("III", profile=profile)
    t = np.linspace(0, s.duration_s, 777)
    d = s.motion.jet(arm, t, 2).derivatives()
    p, v, a = s.path.evaluate(t)
    q, qd, qdd = joint_motion(arm, p, v, a)
    np.testing.assert_allclose(d[0], q, atol=1e-13)
    np.testing.assert_allclose(d[1], qd, atol=1e-12)
    np.testing.assert_allclose(d[2], qdd, atol=1e-11)


def test_jerk_and_snap_are_the_rates_of_acceleration_and_jerk(arm):
    """Central differences (δ = 1e-5 s) inside the pieces; their truncation is ≤ 1e-6 relative."""
    s = variant("III", profile="smooth-jerk")
    delta = 1e-5
    for lo, hi in itertools.pairwise([0.0, *s.path.profile.breakpoints_s]):
        t = np.linspace(lo + 3 * delta, hi - 3 * delta, 40)
        d0 = s.motion.jet(arm, t, 4).derivatives()
        dp = s.motion.jet(arm, t + delta, 4).derivatives()
        dm = s.motion.jet(arm, t - delta, 4).derivatives()
        for k in (2, 3):
            fd = (dp[k] - dm[k]) / (2 * delta)
            assert np.max(np.abs(fd - d0[k + 1])) <= 1e-6 * max(1.0, np.max(np.abs(d0[k + 1])))


def test_the_inverse_dynamics_jet_is_the_inverse_dynamics_and_pinocchio(arm):
    import pinocchio as pin

    from agrosim.model import model_path
    from agrosim.model.pinocchio import load_pinocchio
    from agrosim.physics.dynamics import inverse_dynamics_jet

    s = variant("III", profile="scurve")
    t = np.linspace(0, s.duration_s, 301)
    qj = s.motion.jet(arm, t, 4)
    d = qj.derivatives()
    tau = inverse_dynamics_jet(arm, qj).value
    np.testing.assert_allclose(tau, inverse_dynamics(arm, d[0], d[1], d[2]), atol=1e-11)
    model = load_pinocchio(model_path())
    data = model.createData()
    rnea = np.array([pin.rnea(model, data, *x) for x in zip(d[0], d[1], d[2], strict=True)])
    assert np.abs(tau - rnea).max() < 1e-11 * np.abs(rnea).max()


def test_the_paper_drive_gives_its_linearisation_for_the_modal_checks():
    from agrosim.physics import modes
    from agrosim.plan import build_plan

    plan = build_plan(variant("III"))
    M, C, K = plan.drive.linearisation(plan.arm, plan.command.at_rest())
    expected = modes.paper_drive_modes(plan.arm, plan.command.at_rest())
    got = modes.quadratic_modes(M, C, K)
    np.testing.assert_allclose([m.omega_n_rad_s for m in got], [m.omega_n_rad_s for m in expected])


def test_the_two_inertia_drive_gives_its_linearisation_for_the_modal_checks(preset):
    from agrosim.physics import modes
    from agrosim.plan import build_plan

    if not hasattr(modes, "two_inertia_matrices"):
        pytest.skip("the modal map of two-inertia drives (physics.modes) is not in this version")
    real = build_plan(variant("III", drive=preset))
    M6, C6, K6 = real.drive.linearisation(real.arm, real.command.at_rest())
    np.testing.assert_allclose(np.diag(M6)[3:], preset.rotor_inertia_kgm2)
    fastest = max(abs(m.eigenvalue) for m in modes.quadratic_modes(M6, C6, K6))
    assert 0.8 < preset.fastest_rotor_rate_per_s / fastest <= 1.0

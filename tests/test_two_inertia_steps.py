"""Two-inertia drives under the step checks, the limits and the other motions agrosim plans.

A two-inertia plant has motor modes besides the links': a stiff motor loop (large K_p / B) is
the plant's fastest mode, and every engine must choose or check its step on it. The plan's
fastest mode (the 6-DOF linearisation of :func:`agrosim.physics.modes.two_inertia_matrices`,
link-side feedback included) is checked here against MuJoCo's own finite-difference
linearisation of its two-inertia model and against finite differences of the equations the
analytic engines integrate; the criteria against fine reference runs. Then the other features:
``--drive`` read and checked before any heavy import, input shaping on the drive's own modes
combined with its feedforward, the jets of segmented motions, and a pick cycle on the drive.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from agrosim import choices, engines
from agrosim.engines import mujoco_two_inertia as mj2
from agrosim.errors import LimitError, SimulationError
from agrosim.physics.kinematics import inverse
from agrosim.physics.modes import (
    two_inertia_equilibrium,
    two_inertia_matrices,
    two_inertia_modes,
)
from agrosim.physics.two_inertia import paper_limit_drive, rhs
from agrosim.plan import build_plan
from agrosim.scenario import Scenario, variant
from agrosim.scenario.files import resolve_drive
from agrosim.scenario.segments import Hold, PiecewiseReference
from clirun import assert_one_line_error, heavy_imports_of, run

EXAMPLE = str(Path(__file__).resolve().parents[1] / "examples" / "cycle.toml")
PRESET = resolve_drive("servo_harmonic")
assert PRESET is not None
ACCURACY = 1e-3
"""What the step criteria promise: pointwise gap to a fine run, relative to max |Δp|."""
STIFF_SCALE = 100.0
"""The paper-limit schedule at s = 100 (K_p = 9.6e6 N·m/rad, B = 0.061 kg·m², ζ = 1): its motor
modes, |λ| ≈ 1.26e4 1/s, are the plant's fastest — h·|λ| = 3.1 at MuJoCo's default step, beyond
RK4's stability limit of 2.785 on the negative real axis."""


def _stiff():
    arm = build_plan(variant("I")).nominal
    return paper_limit_drive(arm, "absolute", STIFF_SCALE, float(PRESET.B[0]), float(PRESET.kp[0]))


def _fine(plan) -> np.ndarray:
    lam = plan.modes.fastest_rate_per_s
    h = choices.SAMPLE_PERIOD_S / np.ceil(choices.SAMPLE_PERIOD_S * lam / 0.03)
    return engines.get("analytic-rk4", timestep_s=float(h)).simulate(plan).error


# --- the step criterion on the plant actually simulated ----------------------------------------


@pytest.mark.parametrize(
    "kw",
    [{}, {"payload_kg": 3.0}, {"compensation": "feedback", "profile": "smooth-jerk"}],
    ids=["preset", "payload", "feedback"],
)
def test_the_plans_linearisation_is_the_two_inertia_one_and_its_bound_holds(kw):
    plan = build_plan(variant("III", drive=PRESET, **kw))
    gamma = plan.command.link_feedback_gain
    modes = plan.modes
    d = PRESET
    for p, (M, C, K) in zip(modes.poses_m, modes.matrices, strict=True):
        q_ref = inverse(plan.arm, p, plan.reference.branch)
        *_, M6, C6, K6 = two_inertia_matrices(
            plan.arm, (1 + gamma) * q_ref, d.B, d.k, d.c_t, d.c_b, d.kp, d.kd, gamma
        )
        np.testing.assert_allclose(M, M6, rtol=1e-12)
        np.testing.assert_allclose(C, C6, rtol=1e-12)
        np.testing.assert_allclose(K, K6, rtol=1e-12)
    exact = modes.fastest_rate_per_s
    assert modes.fastest.shape.size == 6  # links and motors
    assert exact <= modes.rate_bound_per_s <= 3 * exact  # an upper bound, and not a loose one
    assert modes.unstable_at_m is None and modes.torque_limited_at_m is None


@pytest.mark.parametrize("gamma", [0.0, 4.0])
def test_the_6dof_matrices_are_the_jacobian_of_the_equations_the_engines_integrate(arm, gamma):
    """Central differences of :func:`agrosim.physics.two_inertia.rhs` (the adaptive engine's and
    the kernel's equations, unclipped) at the rest state, link-side feedback included."""
    q_ref = inverse(arm, np.array([-0.3, 1.25, 1.0]), "up")
    cmd_angle = (1 + gamma) * q_ref
    d = PRESET
    q, theta, M6, C6, K6 = two_inertia_matrices(
        arm, cmd_angle, d.B, d.k, d.c_t, d.c_b, d.kp, d.kd, gamma
    )
    y0 = np.concatenate([q, theta, np.zeros(6)])
    command = np.concatenate([cmd_angle, np.zeros(6)])
    free = np.zeros(3, dtype=np.int64)  # the clip frozen unclipped
    assert np.abs(rhs(arm, d, y0, command, gamma, free)).max() < 1e-9  # at rest
    jac = np.empty((12, 12))
    for j in range(12):
        e = np.zeros(12)
        e[j] = 1e-6
        hi = rhs(arm, d, y0 + e, command, gamma, free)
        lo = rhs(arm, d, y0 - e, command, gamma, free)
        jac[:, j] = (hi - lo) / 2e-6
    Minv = np.linalg.inv(M6)
    expected = np.block([[np.zeros((6, 6)), np.eye(6)], [-Minv @ K6, -Minv @ C6]])
    assert np.abs(jac - expected).max() <= 1e-5 * np.abs(expected).max()


def test_two_inertia_equilibria_agree_with_feedback(arm):
    """The series-spring reduction of physics.modes against Newton on the full rest equations."""
    from agrosim.physics.equilibrium import two_inertia_equilibrium as full

    q_cmd = inverse(arm, np.array([-0.3, 1.25, 1.0]), "up")
    for gamma in (0.0, 4.0):
        q, theta = two_inertia_equilibrium(arm, q_cmd, PRESET.k, PRESET.kp, gamma)
        rest = full(arm, PRESET, q_cmd, None, gamma)
        np.testing.assert_allclose(q, rest.q, atol=1e-12)
        np.testing.assert_allclose(theta, rest.theta, atol=1e-12)


def test_the_fastest_mode_matches_mujocos_finite_difference_linearisation_of_its_drive():
    """MuJoCo's two-inertia model (rotor hinges, tendons, clamped position actuators) linearised
    by central differences of ``mj_forward`` at the rest the plan's modes were taken at."""
    plan = build_plan(variant("III", drive=_stiff(), tail_s=0.1))
    modes = plan.modes
    drive = plan.two_inertia
    assert drive is not None
    q_cmd = inverse(plan.arm, np.array(modes.fastest_at_m), plan.reference.branch)
    q, theta = two_inertia_equilibrium(plan.arm, q_cmd, drive.k, drive.kp)
    m = mj2.prepare(plan.model_file, drive, choices.MUJOCO_TIMESTEP_S, cubic=False)
    qadr, vadr = mj2.addresses(m)
    d = mujoco.MjData(m)
    d.ctrl[:] = mj2.setpoint(drive, np.concatenate([q_cmd, np.zeros(6)])[None])[0]
    x0 = np.concatenate([q, theta, np.zeros(6)])

    def accel(x: np.ndarray) -> np.ndarray:
        d.qpos[qadr], d.qvel[vadr] = x[:6], x[6:]
        mujoco.mj_forward(m, d)
        return d.qacc[vadr].copy()

    jac = np.zeros((12, 12))
    jac[:6, 6:] = np.eye(6)
    for j in range(12):
        e = np.zeros(12)
        e[j] = 1e-7
        jac[6:, j] = (accel(x0 + e) - accel(x0 - e)) / 2e-7
    fastest = np.abs(np.linalg.eigvals(jac)).max()
    assert modes.fastest_rate_per_s == pytest.approx(fastest, rel=1e-4)
    assert modes.fastest_rate_per_s > 10 * build_plan(variant("III")).modes.fastest_rate_per_s


def test_the_preset_keeps_the_default_steps_and_its_fastest_mode_is_a_motors():
    plan = build_plan(variant("III", drive=PRESET))
    assert engines.get("mujoco").step_for(plan).timestep_s == choices.MUJOCO_TIMESTEP_S
    assert engines.get("analytic-rk4").step_for(plan).timestep_s == choices.RK4_TIMESTEP_S
    fastest = plan.modes.fastest
    assert round(fastest.omega_n_rad_s) == 186  # the README's figure
    assert np.linalg.norm(fastest.shape[3:]) > 0.9  # mostly the rotors' coordinates


@pytest.mark.parametrize("name", ["mujoco", "analytic-rk4"])
def test_a_stiff_motor_loop_gets_a_refined_step_that_meets_the_promise(name):
    plan = build_plan(variant("III", drive=_stiff(), tail_s=0.1))
    e = engines.get(name)
    step = e.step_for(plan)
    assert step.refined and step.rate_per_s == plan.modes.fastest_rate_per_s
    assert round(choices.SAMPLE_PERIOD_S / step.timestep_s, 9).is_integer()
    r = e.simulate(plan)
    assert r.settings["timestep_s"] == step.timestep_s and r.settings["timestep_refined"]
    ref = _fine(plan)
    assert np.abs(r.error - ref).max() / np.abs(ref).max() < ACCURACY
    # The default step, forced, is what the check prevents: the run goes unstable.
    with pytest.raises(SimulationError, match=r"unstable|diverged"):
        engines.get(name, timestep_s=step.default_s, check_step=False).simulate(plan)


def test_a_step_given_that_is_too_large_for_the_motor_loop_is_refused_in_one_line(tmp_path):
    drive = _stiff()
    f = tmp_path / "stiff.toml"
    values = "\n".join(f"{k} = {list(v)}" for k, v in drive.to_dict().items() if k != "model")
    f.write_text(f'[drive]\nmodel = "two-inertia"\n{values}\n')
    r = run("simulate", "--variant", "III", "--drive", str(f), "--timestep", "2.5e-4")
    line = assert_one_line_error(r, "too large for MuJoCo's RK4")
    assert "fastest mode (|λ| = 1.258e+04 1/s" in line
    ok = run("simulate", "--variant", "III", "--drive", str(f), "--tail", "0.05")
    assert ok.returncode == 0, ok.stderr
    assert "agrosim: note: mujoco's step refined from 0.25 ms to 0.01587 ms" in ok.stderr


# --- --drive on the command line, checked before anything heavy --------------------------------


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["simulate", "--variant", "I", "--drive", "nonexistent.toml"], "nonexistent.toml"),
        (["simulate", "--variant", "I", "--drive", "BAD"], "BAD"),
        (["sweep", "--vmax", "1", "--amax-ratio", "5", "--drive", "BAD", "--out", "x"], "BAD"),
        (["reproduce", "--drive", "BAD", "--out", "x"], "BAD"),
        (["cycle", "--task", EXAMPLE, "--drive", "BAD", "--out", "x"], "BAD"),
        (["simulate", "--variant", "I", "--drive", "servo_harmonic", "--damper", "relative"],
         "--damper is the paper drive's reading"),
        (["render", "--variant", "I", "--drive", "servo_harmonic", "--out", "x"],
         "render shows the paper's drive"),
        (["modes", "--pose", "-0.3", "1.25", "1.0", "--drive", "servo_harmonic"],
         "modes shows the paper drive's modes"),
        (["cycle", "--task", EXAMPLE, "--drive", "servo_harmonic", "--render",
          "--out", "x"], "--render shows the paper's drive"),
    ],
)  # fmt: skip
def test_drive_errors_are_one_line_before_any_heavy_import(tmp_path, args, needle):
    r, heavy = heavy_imports_of(*[a if a != "x" else str(tmp_path / "o") for a in args])
    assert_one_line_error(r, needle)
    assert heavy == [], heavy
    assert not (tmp_path / "o").exists()


def test_a_malformed_drive_file_is_one_line_before_any_heavy_import(tmp_path):
    f = tmp_path / "d.toml"
    f.write_text('[drive]\nmodel = "two-inertia"\nrotor_inertia_kgm2 = -1\n')
    r, heavy = heavy_imports_of("simulate", "--variant", "I", "--drive", str(f))
    assert_one_line_error(r, "d.toml")
    assert heavy == [], heavy


# --- --drive with input shaping: designed on the drive's modes, on top of its feedforward -----


def test_a_shaper_for_a_two_inertia_drive_is_designed_on_its_own_lowest_mode():
    from agrosim.control.schedule import schedule_time_s
    from agrosim.control.shaping import design_shaper

    plan = build_plan(variant("III", drive=PRESET, compensation="shaped:zv"))
    assert plan.shaper is not None
    arm = plan.nominal  # the controller's arm
    t = schedule_time_s(plan.scenario.motion, "end")
    q_cmd = plan.scenario.motion.at(arm, np.array([t]))[1][0]
    d = PRESET
    own = design_shaper("zv", two_inertia_modes(arm, q_cmd, d.B, d.k, d.c_t, d.c_b, d.kp, d.kd))
    paper = build_plan(variant("III", compensation="shaped:zv")).shaper
    assert paper is not None
    assert plan.shaper.times_s == pytest.approx(own.times_s, rel=1e-12)
    assert abs(plan.shaper.delay_s - paper.delay_s) > 1e-3  # not the paper drive's mode


def test_feedforward_with_shaping_still_follows_the_reference_on_a_two_inertia_drive():
    """The exact inversion along the shaped time law (its jets are the shaped profile's)."""
    s = variant("III", drive=PRESET, profile="smooth-jerk", compensation="feedforward+shaped:zvd")
    plan = build_plan(s)
    assert plan.shaper is not None and plan.duration_s > s.duration_s
    unshaped = build_plan(variant("III", drive=PRESET, profile="smooth-jerk")).command
    assert plan.command.channels == unshaped.channels == 9
    r = engines.get("analytic-rk4").simulate(plan)
    assert r.max_norm_error_m() < 1e-6  # nominal model: the link follows the shaped reference
    cli = run("simulate", "--variant", "III", "--drive", "servo_harmonic", "--profile",
              "smooth-jerk", "--compensation", "feedforward+shaped:zvd", "--engine",
              "analytic-rk4", "--tail", "0.05")  # fmt: skip
    assert cli.returncode == 0, cli.stderr
    assert "two-inertia drive" in cli.stdout and "compensation feedforward+shaped:zvd" in cli.stdout


def test_the_shaped_profile_gives_the_derivatives_of_its_time_law():
    plan = build_plan(variant("III", profile="smooth-jerk", compensation="shaped:zvd"))
    profile = plan.reference.path.profile  # type: ignore[attr-defined]
    t = np.linspace(-0.05, plan.duration_s + 0.05, 97)
    d = profile.derivatives(t, 4)
    s, sd, sdd = profile.evaluate(t)
    np.testing.assert_allclose(d[:3], [s, sd, sdd], atol=1e-12)
    h = 1e-6
    jerk = (profile.evaluate(t + h)[2] - profile.evaluate(t - h)[2]) / (2 * h)
    assert np.abs(d[3] - jerk).max() < 1e-5 * np.abs(d[3]).max()
    assert profile.continuous_derivatives == profile.base.continuous_derivatives


# --- motions made of segments: their jets, the end of a run, a pick cycle ---------------------


def test_a_piecewise_motion_gives_each_segments_jet_on_its_own_clock(arm):
    from agrosim.scenario.timing import joint_move
    from agrosim.scenario.trajectories import JointLimits

    q0, q1 = np.array([0.3, 0.6, -1.0]), np.array([0.5, 0.4, -0.8])
    zero = np.zeros(3)
    move = joint_move(arm, (q0, zero, zero), (q1, zero, zero), JointLimits(6.0, 15.0, 200.0))
    ref = PiecewiseReference((Hold(tuple(q0), 0.2, arm), move, Hold(tuple(q1), 0.1, arm)))
    t = np.linspace(0.0, ref.duration_s, 401)
    jet = ref.jet(arm, t, 4).derivatives()
    _, q, qd, qdd = ref.at(arm, t)
    np.testing.assert_allclose(jet[0], q, atol=1e-15)
    np.testing.assert_allclose(jet[1], qd, atol=1e-15)
    np.testing.assert_allclose(jet[2], qdd, atol=1e-12)
    in_move = (t > 0.2) & (t < 0.2 + move.duration_s)
    np.testing.assert_allclose(jet[3][in_move], move.jerk(t[in_move] - 0.2), atol=1e-12)
    assert ref.continuous_derivatives == 2  # the moves' jerk steps at their knots


def test_a_run_that_ends_a_rounding_hair_before_its_last_sample_fills_it():
    """0.7 + 0.1 s of holds and a 0.01 s tail end at 0.8099999999999999 s: the sample at 0.81 s
    is the end state."""
    q = build_plan(variant("I")).q0
    arm = build_plan(variant("I")).nominal
    ref = PiecewiseReference((Hold(tuple(q), 0.7, arm), Hold(tuple(q), 0.1, arm)))
    assert ref.duration_s < 0.8
    plan = build_plan(Scenario(drive=PRESET, tail_s=0.01), reference=ref)
    assert plan.end_time_s < 0.81
    for name in engines.names():
        r = engines.get(name).simulate(plan)
        assert r.t[-1] == pytest.approx(0.81) and np.isfinite(r.p).all(), name


def test_the_feedforward_of_a_drive_without_transmission_damping_is_refused_on_a_cycle(arm):
    from agrosim.errors import DriveError
    from agrosim.scenario.timing import joint_move
    from agrosim.scenario.trajectories import JointLimits

    q0, q1 = np.array([0.3, 0.6, -1.0]), np.array([0.5, 0.4, -0.8])
    zero = np.zeros(3)
    move = joint_move(arm, (q0, zero, zero), (q1, zero, zero), JointLimits(6.0, 15.0, 200.0))
    rigid = PRESET.with_values(transmission_damping_nms_per_rad=0.0)
    s = Scenario(drive=rigid, compensation="feedforward")
    with pytest.raises(DriveError, match="needs q⁗") as exc:
        build_plan(s, reference=PiecewiseReference((move,)))
    assert "\n" not in str(exc.value)


def test_a_pick_cycle_runs_on_a_two_inertia_drive(tmp_path):
    task = tmp_path / "two.toml"
    task.write_text(
        "[task]\nhome_m = [0.6, 0.4, 0.6]\nfruits_m = [[-0.15, 1.25, 0.95], [0.30, 1.20, 1.10]]\n"
        "dwell_s = 0.25\ntolerance_m = 0.002\napproach_m = 0.05\n"
    )
    out = tmp_path / "cycle"
    r = run("cycle", "--task", str(task), "--drive", "servo_harmonic", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    import json

    s = json.loads((out / "cycle.json").read_text())
    assert s["drive"]["model"] == "two-inertia"
    assert s["drive"]["drive"] == PRESET.to_dict()
    for name in choices.PLANNERS:
        assert s[name]["tolerance_met"]["mujoco"], name
    assert s["cycle_time_s"] < s["baseline_cycle_time_s"]


def test_a_batch_of_both_drives_keeps_each_cases_numbers():
    cases = [variant("III", tail_s=0.1), variant("III", drive=PRESET, tail_s=0.1)]
    for name in ("mujoco", "analytic-rk4"):
        e = engines.get(name)
        batch = e.simulate_batch(cases)
        assert batch.peak_motor_torque_nm is not None
        assert np.isnan(batch.peak_motor_torque_nm[0]).all()
        for i, s in enumerate(cases):
            single = e.simulate(s)
            np.testing.assert_allclose(
                batch.max_abs_error_all_m[i], single.max_abs_error_m(), rtol=1e-9, atol=1e-15
            )


def test_the_memory_check_counts_the_steps_of_the_refined_step():
    """A refined step multiplies the steps: the estimate at that step is what is checked."""
    from agrosim.scenario.budget import limits

    plan = build_plan(variant("III", drive=_stiff(), tail_s=1.0))
    with limits(memory_bytes=50 * 2**20), pytest.raises(LimitError, match=r"steps of 1\.587e-05 s"):
        engines.get("mujoco").simulate(plan)

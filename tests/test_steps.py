"""Numbers the engines can vouch for: each step is checked against the arm's fastest mode.

The fastest mode comes from the plan (the QEP of :mod:`agrosim.physics.modes` along the path);
it is checked here against MuJoCo's own linearisation by finite differences, and the engines'
step criteria against fine reference runs.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from agrosim import choices, engines
from agrosim.engines.mujoco import prepare_model
from agrosim.errors import LimitError, SimulationError
from agrosim.physics.kinematics import inverse
from agrosim.physics.modes import paper_drive_matrices
from agrosim.plan import build_plan
from agrosim.scenario import variant
from clirun import assert_one_line_error, run

STIFF = variant("III", stiffness_nm_per_rad=1e8, tail_s=0.1)
"""4000 times the paper's drive stiffness: |λ| = 8163 1/s, h·|λ| = 2 at the default step."""
ACCURACY = 1e-3
"""What the criteria promise: pointwise gap to a fine run, relative to max |Δp|."""


def _fine(plan) -> np.ndarray:
    lam = plan.modes.fastest_rate_per_s
    h = choices.SAMPLE_PERIOD_S / np.ceil(choices.SAMPLE_PERIOD_S * lam / 0.03)
    return engines.get("analytic-rk4", timestep_s=float(h)).simulate(plan).error


def test_fastest_mode_matches_mujocos_finite_difference_linearisation():
    plan = build_plan(STIFF)
    modes = plan.modes
    q_cmd = inverse(plan.arm, np.array(modes.fastest_at_m), plan.reference.branch)
    q_rest, *_ = paper_drive_matrices(
        plan.arm, q_cmd, plan.stiffness_nm_per_rad, plan.damping_nms_per_rad
    )
    m = prepare_model(plan)
    d = mujoco.MjData(m)
    d.ctrl[:3] = q_cmd

    def qacc(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        return d.qacc.copy()

    jac = np.zeros((6, 6))
    jac[:3, 3:] = np.eye(3)
    for j in range(6):  # central differences of MuJoCo's forward dynamics
        e = np.zeros(6)
        e[j] = 1e-6
        x_hi, x_lo = (
            np.concatenate([q_rest, np.zeros(3)]) + e,
            np.concatenate([q_rest, np.zeros(3)]) - e,
        )
        jac[3:, j] = (qacc(x_hi[:3], x_hi[3:]) - qacc(x_lo[:3], x_lo[3:])) / 2e-6
    fastest = np.abs(np.linalg.eigvals(jac)).max()
    assert modes.fastest_rate_per_s == pytest.approx(fastest, rel=1e-5)


def test_the_paper_arm_keeps_the_default_steps():
    plan = build_plan(variant("III"))
    assert engines.get("mujoco").step_for(plan).timestep_s == choices.MUJOCO_TIMESTEP_S
    assert engines.get("analytic-rk4").step_for(plan).timestep_s == choices.RK4_TIMESTEP_S


@pytest.mark.parametrize("name", ["mujoco", "analytic-rk4"])
def test_a_stiff_arm_gets_a_refined_step_that_meets_the_promise(name):
    plan = build_plan(STIFF)
    e = engines.get(name)
    step = e.step_for(plan)
    assert step.refined
    assert round(choices.SAMPLE_PERIOD_S / step.timestep_s, 9).is_integer()
    r = e.simulate(plan)
    ref = _fine(plan)
    assert r.settings["timestep_s"] == step.timestep_s and r.settings["timestep_refined"]
    gap = np.abs(r.error - ref).max() / np.abs(ref).max()
    assert gap < ACCURACY, gap
    # The default step, forced, is what the check prevents: it diverges (h·|λ| = 4.1 for the
    # RK4 engine) or is far more than the promise off (h·|λ| = 2.0 for MuJoCo).
    forced = engines.get(name, timestep_s=step.default_s, check_step=False)
    try:
        wrong = forced.simulate(plan).error
    except SimulationError:
        return
    assert np.abs(wrong - ref).max() / np.abs(ref).max() > 20 * ACCURACY


def test_a_step_given_that_is_too_large_is_refused_with_the_one_that_would_do():
    plan = build_plan(STIFF)
    with pytest.raises(LimitError, match=r"too large for MuJoCo's RK4") as err:
        engines.get("mujoco", timestep_s=2.5e-4).simulate(plan)
    largest = err.value.value
    assert err.value.setting == "timestep" and largest is not None
    r = engines.get("mujoco", timestep_s=largest).simulate(plan)  # that one is accepted
    assert np.abs(r.error - _fine(plan)).max() / np.abs(r.error).max() < ACCURACY


def test_a_batch_runs_each_case_at_its_own_step_with_its_single_numbers():
    cases = [variant("III", tail_s=0.1), STIFF, variant("II", tail_s=0.1)]
    for name in ("mujoco", "analytic-rk4"):
        e = engines.get(name)
        batch = e.simulate_batch(cases)
        for i, s in enumerate(cases):
            single = e.simulate(s)
            np.testing.assert_allclose(
                batch.max_abs_error_all_m[i], single.max_abs_error_m(), rtol=1e-9, atol=1e-15
            )


def test_a_floppy_arm_is_warned_about_and_strict_refuses_it():
    r = run("simulate", "--variant", "III", "--stiffness", "1e-3", "--tail", "0.05")
    assert r.returncode == 0
    warnings = [x for x in r.stderr.splitlines() if x.startswith("agrosim: warning: ")]
    assert any("cannot rest" in w for w in warnings), r.stderr
    assert any("% of the arm's reach (warning above 5 %)" in w for w in warnings), r.stderr
    assert "Traceback" not in r.stderr
    strict = run("simulate", "--variant", "III", "--stiffness", "1e-3", "--strict")
    assert_one_line_error(strict, "(--strict)")


def test_the_paper_arm_runs_without_a_word_on_stderr():
    r = run("simulate", "--variant", "III", "--tail", "0.05")
    assert r.returncode == 0 and r.stderr == "", r.stderr


def test_the_command_line_says_when_it_refines_the_step():
    r = run("simulate", "--variant", "III", "--stiffness", "1e8", "--tail", "0.05")
    assert r.returncode == 0, r.stderr
    assert "agrosim: note: mujoco's step refined from 0.25 ms to 0.02439 ms" in r.stderr
    assert "(RK4, step 0.02439 ms)" in r.stdout  # 1 ms / 41: h·|λ| ≤ 0.2 at |λ| = 8163 1/s
    assert "above half the 1000 Hz sample rate" in r.stderr  # 1.3 kHz sampled at 1 kHz


def test_the_adaptive_engine_is_refused_when_it_would_need_too_many_steps():
    plan = build_plan(variant("III", stiffness_nm_per_rad=1e12))
    with pytest.raises(LimitError, match="adaptive steps, above the limit") as err:
        engines.get("analytic").simulate(plan)
    assert err.value.setting == "adaptive_steps"
    assert err.value.value == pytest.approx(8.163e5 * plan.end_time_s / 1.1, rel=1e-3)


@pytest.mark.parametrize(
    "kw",
    [{}, {"stiffness_nm_per_rad": 1e8}, {"damping_nms_per_rad": 2e4}, {"payload_kg": 3.0},
     {"compensation": "feedback"}],
)  # fmt: skip
def test_path_linearisation_is_the_modes_modules_and_its_bound_holds(kw):
    plan = build_plan(variant("III", **kw))
    modes = plan.modes
    for p, (M, C, K) in zip(modes.poses_m, modes.matrices, strict=True):
        q_cmd = inverse(plan.arm, p, plan.reference.branch)
        _, M_ref, C_ref, K_ref = paper_drive_matrices(
            plan.arm, q_cmd, plan.stiffness_nm_per_rad, plan.damping_nms_per_rad
        )
        np.testing.assert_allclose(M, M_ref, rtol=1e-12)
        np.testing.assert_array_equal(C, C_ref)
        np.testing.assert_allclose(K, K_ref, rtol=1e-12)
    exact = modes.fastest_rate_per_s
    assert exact <= modes.rate_bound_per_s <= 3 * exact  # an upper bound, and not a loose one

"""The engines agree: MuJoCo stepping the MJCF model vs the analytic model under scipy.

Tolerance: 2 µm pointwise on Δp(t), the foundation's requirement. At the default RK4 step of
0.25 ms the measured gap is below 0.1 µm (validation/engine_agreement.py prints it), so the bound
has a 20× margin and would catch any modelling difference (a wrong damper reading, a lost
Coriolis term, a held-command lag) — each of those costs tens of µm or more.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import pytest

from agrosim import choices, engines
from agrosim.engines.mujoco import prepare_model, static_equilibrium_mujoco
from agrosim.physics.equilibrium import static_equilibrium
from agrosim.plan import build_plan
from agrosim.scenario import variant

AGREEMENT_M = choices.ENGINE_AGREEMENT_M
VARIANT_I_AGREEMENT_M = 20e-6  # the registry's promise: every engine within 20 µm of MuJoCo


@functools.cache
def _pair(name: str, damper: str):
    s = variant(name, damper=damper)
    return engines.get("mujoco").simulate(s), engines.get("analytic").simulate(s)


@pytest.mark.parametrize("damper", ["relative", "absolute"])
@pytest.mark.parametrize("name", ["I", "II", "III"])
def test_engines_agree_pointwise(name, damper):
    rm, ra = _pair(name, damper)
    np.testing.assert_array_equal(rm.t, ra.t)
    np.testing.assert_allclose(rm.p_cmd, ra.p_cmd, rtol=0, atol=1e-15)
    gap = np.abs(rm.error - ra.error).max()
    assert gap < AGREEMENT_M, f"engines differ by {gap * 1e6:.3f} µm"
    assert np.abs(rm.error).max() > 1e-3  # the arm really deflects: the comparison is not void


def test_registry_lists_every_engine_and_each_reproduces_variant_i():
    assert engines.names() == ("mujoco", "analytic", "analytic-rk4")
    reference = engines.get("mujoco").simulate(variant("I"))
    ref = reference.max_abs_error_m(reference.duration_s)
    for name in engines.names():
        r = engines.get(name).simulate(variant("I"))
        assert r.engine == name
        gap = np.abs(r.max_abs_error_m(r.duration_s) - ref).max()
        assert gap < VARIANT_I_AGREEMENT_M, f"{name}: {gap * 1e6:.3f} µm from MuJoCo"
        assert isinstance(engines.get(name), engines.Engine)


def test_unknown_engine_and_setting_are_one_line_errors():
    from agrosim.errors import ScenarioError

    with pytest.raises(ScenarioError, match="engine 'gpu' is unknown"):
        engines.get("gpu")
    with pytest.raises(ScenarioError, match="unexpected keyword"):
        engines.get("analytic", timestep_s=1e-3)


def test_single_and_batch_agree_on_every_engine():
    cases = [variant("III", tail_s=0.2), variant("II", damper="relative", tail_s=0.1)]
    for name in engines.names():
        e = engines.get(name)
        batch = e.simulate_batch(cases)
        for i, s in enumerate(cases):
            r = e.simulate(s)
            np.testing.assert_allclose(
                batch.max_abs_error_motion_m[i], r.max_abs_error_m(s.duration_s), rtol=1e-12
            )
            np.testing.assert_allclose(batch.final_error_m[i], r.error[-1], rtol=1e-9, atol=1e-15)


def test_damper_readings_differ():
    """The two readings give measurably different errors, so the agreement above tests each."""
    rel, _ = _pair("III", "relative")
    ab, _ = _pair("III", "absolute")
    assert np.abs(rel.error - ab.error).max() > 100 * AGREEMENT_M


def test_held_command_at_step_start_is_worse():
    """The midpoint command is what buys the agreement: the step-start hold lags by dt/2."""
    ra = _pair("III", "relative")[1]
    start = engines.get("mujoco", control_timing="start").simulate(
        variant("III", damper="relative")
    )
    assert np.abs(start.error - ra.error).max() > 10 * AGREEMENT_M


def test_static_equilibrium_both_engines(arm):
    plan = build_plan(variant("I"))
    q_cmd = plan.command.at_rest()
    k = np.array(arm.stiffness_nm_per_rad)
    q_an = static_equilibrium(arm, q_cmd, k)
    np.testing.assert_array_equal(plan.q0, q_an)
    m = prepare_model(plan)
    q_mj = static_equilibrium_mujoco(m, q_cmd)
    np.testing.assert_allclose(q_mj, q_an, rtol=0, atol=1e-13)
    # At rest there, MuJoCo's net generalised force vanishes: the arm does not move.
    d = mujoco.MjData(m)
    d.qpos[:] = plan.q0
    d.ctrl[:3] = q_cmd
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.qacc, 0, atol=1e-9)
    assert np.abs(q_cmd - q_an).max() > 1e-3  # gravity really sags the arm (≈ 4 mrad)


def test_runs_start_at_rest_in_equilibrium_and_sag():
    rm, ra = _pair("I", "relative")
    # At t = 0 P sits below its command by the static deflection (a few mm), in both engines.
    assert rm.error[0, 2] < -1e-3
    np.testing.assert_allclose(rm.error[0], ra.error[0], atol=1e-12)


def test_undeflected_start_has_no_initial_error():
    r = engines.get("mujoco").simulate(variant("III", initial="undeflected"))
    np.testing.assert_allclose(r.error[0], 0, atol=1e-15)


def test_mujocos_cubic_control_history_is_third_order_for_the_paper_drive():
    """Read at every RK4 stage, the command errs by O(h³) instead of the held midpoint's O(h²):
    on variant III 2.4e-10 m against 6.5e-8 m of the adaptive engine (measured)."""
    s = variant("III")
    ref = engines.get("analytic").simulate(s)
    cubic = engines.get("mujoco", control_timing="cubic").simulate(s)
    mid = engines.get("mujoco").simulate(s)
    assert mid.settings["control_timing"] == "midpoint"
    gap_cubic = np.abs(cubic.error - ref.error).max()
    assert gap_cubic < 1e-9 < np.abs(mid.error - ref.error).max()


SOLVER_AGREEMENT_M = 1e-9
"""Compiled against scipy's DOP853, pointwise on P: both at rtol 1e-10, and the largest gap
measured over both dampers, both equation sets and the three variants is 1.0e-10 m (10× margin);
a wrong stage coefficient or a right-hand-side term off costs micrometres."""


@pytest.mark.parametrize(
    ("name", "overrides", "equations"),
    [
        ("III", {"damper": "absolute"}, "printed"),
        ("II", {"damper": "relative"}, "derived"),
        ("III", {"compensation": "feedforward", "payload_kg": 0.5}, "derived"),
        ("I", {"profile": "sine", "initial": "undeflected"}, "derived"),
    ],
    ids=["III-absolute-printed", "II-relative", "III-feedforward-payload", "I-sine-undeflected"],
)
def test_compiled_dop853_matches_scipys(name, overrides, equations):
    s = variant(name, **overrides)
    compiled = engines.get("analytic", equations=equations).simulate(s)
    reference = engines.get("analytic", equations=equations, solver="scipy").simulate(s)
    assert compiled.settings["solver"] == "compiled" and reference.settings["solver"] == "scipy"
    np.testing.assert_array_equal(compiled.t, reference.t)
    gap = np.abs(compiled.p - reference.p).max()
    assert gap < SOLVER_AGREEMENT_M, f"the solvers differ by {gap:.3g} m"
    assert np.abs(reference.error).max() > 1e-4  # the arm deflects: the comparison is not void

"""The two engines agree: MuJoCo stepping the MJCF model vs the analytic model under scipy.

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

from agrosim.engines import simulate_analytic, simulate_mujoco
from agrosim.engines.mujoco import prepare_model, static_equilibrium_mujoco
from agrosim.equilibrium import static_equilibrium
from agrosim.scenario import variant

AGREEMENT_M = 2e-6


@functools.cache
def _pair(name: str, damping: str):
    s = variant(name, damping=damping)
    return simulate_mujoco(s), simulate_analytic(s)


@pytest.mark.parametrize("damping", ["relative", "absolute"])
@pytest.mark.parametrize("name", ["I", "II", "III"])
def test_engines_agree_pointwise(name, damping):
    rm, ra = _pair(name, damping)
    np.testing.assert_array_equal(rm.t, ra.t)
    np.testing.assert_allclose(rm.p_cmd, ra.p_cmd, rtol=0, atol=1e-15)
    gap = np.abs(rm.error - ra.error).max()
    assert gap < AGREEMENT_M, f"engines differ by {gap * 1e6:.3f} µm"
    assert np.abs(rm.error).max() > 1e-3  # the arm really deflects: the comparison is not void


def test_damping_readings_differ():
    """The two readings give measurably different errors, so the agreement above tests each."""
    rel, _ = _pair("III", "relative")
    ab, _ = _pair("III", "absolute")
    assert np.abs(rel.error - ab.error).max() > 100 * AGREEMENT_M


def test_held_command_at_step_start_is_worse():
    """The midpoint command is what buys the agreement: the step-start hold lags by dt/2."""
    s = variant("III")
    ra = _pair("III", "relative")[1]
    start = simulate_mujoco(s, control_timing="start")
    assert np.abs(start.error - ra.error).max() > 10 * AGREEMENT_M


def test_static_equilibrium_both_engines(arm):
    s = variant("I")
    q_cmd = s.reference(arm, np.array([0.0]))[1][0]
    k = np.array(arm.stiffness)
    q_an = static_equilibrium(arm, q_cmd, k)
    m = prepare_model(s)
    q_mj = static_equilibrium_mujoco(m, q_cmd)
    np.testing.assert_allclose(q_mj, q_an, rtol=0, atol=1e-13)
    # At rest there, MuJoCo's net generalised force vanishes: the arm does not move.
    d = mujoco.MjData(m)
    d.qpos[:] = q_mj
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
    r = simulate_mujoco(variant("III", initial="undeflected"))
    np.testing.assert_allclose(r.error[0], 0, atol=1e-15)

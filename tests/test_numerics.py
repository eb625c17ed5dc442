"""Numerical guards: energy conservation, step convergence, determinism, warnings surfaced."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from agrosim import engines
from agrosim.errors import SimulationError
from agrosim.model import load_mujoco
from agrosim.physics.dynamics import mass_matrix, terms
from agrosim.scenario import variant

Q0 = np.array([0.3, 0.4, -1.1])
QD0 = np.array([1.5, -1.0, 2.0])
ENERGY_DRIFT = 1e-6  # relative, over 5 s (the bound)


def _potential(arm, q):
    return arm.g * (
        arm.m2 * arm.r2 * np.sin(q[..., 1])
        + arm.m3 * (arm.l2 * np.sin(q[..., 1]) + arm.r3 * np.sin(q[..., 1] + q[..., 2]))
    )


def test_energy_conserved_in_mujoco_rk4_without_damping_and_actuators():
    m = load_mujoco()
    m.actuator_gainprm[:] = 0
    m.actuator_biasprm[:] = 0
    m.dof_damping[:] = 0
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    m.opt.timestep = 2.5e-4
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = Q0, QD0
    mujoco.mj_forward(m, d)
    e0 = d.energy.sum()
    scale = abs(d.energy[1]) + abs(d.energy[0])
    drift = 0.0
    for _ in range(int(5.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
        drift = max(drift, abs(d.energy.sum() - e0))
    assert drift / scale < ENERGY_DRIFT, drift / scale


def test_energy_conserved_by_the_analytic_model(arm):
    def rhs(_t, y):
        M, h, G = terms(arm, y[:3], y[3:])
        return np.concatenate([y[3:], np.linalg.solve(M, -h - G)])

    sol = solve_ivp(
        rhs,
        (0, 5),
        np.concatenate([Q0, QD0]),
        method="DOP853",
        rtol=1e-11,
        atol=1e-12,
        dense_output=False,
        t_eval=np.linspace(0, 5, 501),
    )
    q, qd = sol.y[:3].T, sol.y[3:].T
    kinetic = 0.5 * np.einsum("ni,nij,nj->n", qd, mass_matrix(arm, q), qd)
    energy = kinetic + _potential(arm, q)
    drift = np.abs(energy - energy[0]).max() / (kinetic[0] + abs(_potential(arm, Q0)))
    assert drift < ENERGY_DRIFT, drift


def test_halving_the_step_changes_max_error_by_less_than_0_1_percent():
    s = variant("III")
    coarse = engines.get("mujoco").simulate(s).max_abs_error_m()
    fine = engines.get("mujoco", timestep_s=1.25e-4).simulate(s).max_abs_error_m()
    assert np.abs(coarse - fine).max() / fine.max() < 1e-3
    b1 = engines.get("analytic-rk4").simulate_batch([s]).max_abs_error_all_m[0]
    b2 = engines.get("analytic-rk4", timestep_s=2.5e-4).simulate_batch([s]).max_abs_error_all_m[0]
    assert np.abs(b1 - b2).max() / b2.max() < 1e-3


@pytest.mark.parametrize("engine", engines.names())
def test_runs_are_bit_identical(engine):
    s = variant("III", tail_s=0.2)
    a, b = engines.get(engine).simulate(s), engines.get(engine).simulate(s)
    np.testing.assert_array_equal(a.p, b.p)
    np.testing.assert_array_equal(a.q, b.q)


def test_batch_runs_are_bit_identical():
    cases = [variant("III", tail_s=0.2), variant("II", tail_s=0.1)]
    e = engines.get("analytic-rk4")
    a, b = e.simulate_batch(cases), e.simulate_batch(cases)
    np.testing.assert_array_equal(a.max_abs_error_all_m, b.max_abs_error_all_m)
    np.testing.assert_array_equal(a.final_error_m, b.final_error_m)


def test_mujoco_instability_surfaces_as_an_error_with_its_time():
    # With the step check off: what a step far too large for the arm does.
    mj = engines.get("mujoco", timestep_s=1e-3, check_step=False)
    with pytest.raises(SimulationError, match=r"mjWARN_BADQACC at t = 0\.002 s"):
        mj.simulate(variant("III", stiffness_nm_per_rad=1e9))


def test_batch_divergence_names_the_time():
    rk4 = engines.get("analytic-rk4", timestep_s=1e-3, check_step=False)
    with pytest.raises(SimulationError, match=r"diverged in the RK4 engine at t = \d"):
        rk4.simulate_batch([variant("III", stiffness_nm_per_rad=1e9)])

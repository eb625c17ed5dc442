"""Analytic engine: the arm's equations of motion integrated by scipy, beside MuJoCo.

State y = (θ, θ̇). The drives follow :func:`agrosim.drives.drive_torque`; the command is the IK of
the path evaluated at the integrator's own times (no held controls), and the integration is split
at the profile's breakpoints, where the commanded acceleration jumps, so that the adaptive
high-order method (DOP853) never steps across a discontinuity.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import scipy
from scipy.integrate import solve_ivp
from scipy.interpolate import PPoly

from agrosim.command import DriveCommand
from agrosim.compensation import effective_drive
from agrosim.drives import drive_torque
from agrosim.dynamics import Equations, terms
from agrosim.engines.grid import DEFAULT_SAMPLE_PERIOD_S, sample_times
from agrosim.equilibrium import static_equilibrium
from agrosim.errors import SimulationError
from agrosim.kinematics import forward
from agrosim.model import ArmParameters, load_parameters
from agrosim.result import SimulationResult, drive_settings
from agrosim.scenario import Scenario

DEFAULT_RTOL = 1e-10
DEFAULT_ATOL = 1e-12
"""Tolerances of DOP853 (absolute in [rad] and [rad/s]); they keep the engine's own error far
below the 2 µm engine-agreement bound (see tests/test_engines.py)."""


def simulate_analytic(
    scenario: Scenario,
    path: str | Path | None = None,
    equations: Equations = "derived",
    sample_period_s: float = DEFAULT_SAMPLE_PERIOD_S,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    arm: ArmParameters | None = None,
    payload_kg: float = 0.0,
) -> SimulationResult:
    """Simulate ``scenario`` with the analytic model.

    Args:
        scenario: What to simulate.
        path: MJCF file the parameters are read from (default ``models/agrorobot.xml``).
        equations: ``derived`` (verified) or ``printed`` (eqs 1–3 as the paper prints them).
        sample_period_s: Output spacing [s].
        rtol: Relative tolerance of the integrator.
        atol: Absolute tolerance of the integrator.
        arm: Parameters to use instead of reading ``path`` (e.g. with J_X = 0).
        payload_kg: Point mass at P [kg], merged into link 3 (unknown to a shaped command).

    Returns:
        The sampled time series.
    """
    arm = arm if arm is not None else load_parameters(path)
    scenario.check(arm)
    nominal = arm  # what the controller's command is computed from (it never sees a payload)
    if payload_kg:
        arm = arm.with_payload(payload_kg)
    k, c = effective_drive(scenario, nominal)
    t_out = sample_times(scenario.end_time_s, sample_period_s)
    p_cmd, _, _, _ = scenario.reference(arm, t_out)
    drive = DriveCommand(scenario, nominal)
    q_cmd, _ = drive.sample(t_out)
    command: PPoly | None = None  # the current piece's interpolant (set per segment below)

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        q, qd = y[:3], y[3:]
        qc, qdc = np.split(command(t), 2)  # type: ignore[misc]
        tau = drive_torque(q, qd, qc, qdc, k, c, scenario.damping)
        M, h, G = terms(arm, q, qd, equations)
        return np.concatenate([qd, np.linalg.solve(M, tau - h - G)])

    rest = drive.at_rest()
    q0 = static_equilibrium(arm, rest, k) if scenario.initial == "equilibrium" else rest
    y = np.concatenate([q0, np.zeros(3)])
    ta, tb, T = scenario.path.profile.breakpoints_s
    edges = sorted({0.0, ta, tb, T, scenario.end_time_s})
    q_out = np.empty_like(q_cmd)
    q_out[0] = q0
    nfev = 0
    for lo, hi in itertools.pairwise(edges):
        if hi <= lo:
            continue
        sel = np.flatnonzero((t_out > lo) & (t_out < hi - 1e-12))
        t_eval = np.append(t_out[sel], hi)  # the segment's end carries the state on
        command = drive.segment_interpolant(lo, hi)
        sol = solve_ivp(rhs, (lo, hi), y, method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol)
        if not sol.success:
            raise SimulationError(
                f"the analytic integration failed between t = {lo:.6g} s and "
                f"{hi:.6g} s: {sol.message}"
            )
        nfev += sol.nfev
        q_out[sel] = sol.y[:3, :-1].T
        y = sol.y[:, -1].copy()
        at_end = np.flatnonzero(np.abs(t_out - hi) <= 1e-12)
        q_out[at_end] = y[:3]
    if not np.all(np.isfinite(q_out)):
        raise SimulationError("the analytic integration diverged (non-finite state)")
    settings = {
        "method": "DOP853",
        "rtol": rtol,
        "atol": atol,
        "equations": equations,
        "sample_period_s": sample_period_s,
        "rhs_evaluations": nfev,
        **drive_settings(scenario, nominal, payload_kg),
        "scipy_version": scipy.__version__,
    }
    return SimulationResult(
        "analytic", scenario, t_out, p_cmd, forward(arm, q_out), q_cmd, q_out, settings
    )

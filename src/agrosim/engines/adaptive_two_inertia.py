"""The adaptive analytic engine for two-inertia drives: 12 states, clip switches as events.

The right-hand side (:func:`agrosim.physics.two_inertia.rhs`) is smooth except where the command
is not (the profile's breakpoints) and where a motor torque enters or leaves its clip. The
high-order solver (DOP853 by default) never steps across either:

* the integration is split at every breakpoint of the command;
* inside a piece the clip is *frozen* per joint (mode 0: τ_m = u; ±1: τ_m = ±τ_max), and
  terminal events on the unclipped torque u_i(t, y) crossing ±τ_max_i — only the crossings that
  leave the current mode — stop the integration at the switch, located by scipy's root finder on
  the dense output; the mode flips there and the integration restarts from the event's state.

At a piece's start the mode is read from u(t⁺): 0 within ±τ_max, else sign(u). The exact clipped
time per joint within [0, T] is the sum of the frozen segments' durations.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from agrosim.engines.base import DriveSeries, SimulationResult
from agrosim.engines.sampling import sample_times
from agrosim.errors import SimulationError
from agrosim.physics.kinematics import forward
from agrosim.physics.two_inertia import (
    clip_mode,
    motor_torque,
    rhs,
    split_state,
    unclipped_motor_torque,
)
from agrosim.plan import Plan

Array = NDArray[np.float64]

MAX_SWITCHES = 10_000
"""More clip switches than this in one run is chattering: an error."""
ROUNDING = 1e-12
"""Relative gap between a sample time and the run's end below which they are one time."""


def _event_targets(mode: NDArray[np.int64]) -> list[tuple[int, int]]:
    """(joint, mode after it) for each event of :func:`_events`, in the same order."""
    out = []
    for i, mi in enumerate(mode):
        out += [(i, 1), (i, -1)] if mi == 0 else [(i, 0)]
    return out


def _events(plan: Plan, f: Callable[[float], Array], mode: NDArray[np.int64]) -> list[Any]:
    """Terminal events on u_i ∓ τ_max_i that leave the current clip mode."""
    drive = plan.two_inertia
    assert drive is not None
    kp, kd, g = drive.kp, drive.kd, plan.command.link_feedback_gain
    events = []

    def make(i: int, bound: float, direction: int) -> Callable[[float, Array], float]:
        def event(t: float, y: Array) -> float:
            c = f(t)
            u = kp[i] * (c[i] - y[3 + i] - g * y[i]) + kd[i] * (c[3 + i] - y[9 + i] - g * y[6 + i])
            return float(u + c[6 + i] - bound)

        event.terminal = True  # type: ignore[attr-defined]
        event.direction = direction  # type: ignore[attr-defined]
        return event

    for i, mi in enumerate(mode):
        tmax = float(drive.tau_max[i])
        if mi == 0:
            events += [make(i, tmax, +1), make(i, -tmax, -1)]
        elif mi == 1:
            events.append(make(i, tmax, -1))
        else:
            events.append(make(i, -tmax, +1))
    return events


def simulate_two_inertia(
    engine: str, plan: Plan, sample_period_s: float, rtol: float, atol: float, method: str
) -> SimulationResult:
    """Integrate one plan with a two-inertia drive from its rest state (module doc).

    Raises:
        SimulationError: the integration failed or the clip chattered.
    """
    drive = plan.two_inertia
    assert drive is not None
    arm, command, gamma = plan.arm, plan.command, plan.command.link_feedback_gain
    end = plan.end_time_s
    T = plan.duration_s
    t_out = sample_times(end, sample_period_s)
    y = plan.state0
    edges = sorted({0.0, *[b for b in command.breakpoints_s if b < end], end})
    Y = np.full((t_out.size, 12), np.nan)
    Y[0] = y
    switches: list[tuple[float, int, int]] = []
    saturated = np.zeros(3)
    nfev = 0
    for lo, hi in itertools.pairwise(edges):
        if hi <= lo:
            continue
        f = command.interpolant(lo, hi)
        t = lo
        mode = clip_mode(drive, unclipped_motor_torque(drive, y, f(lo), gamma))
        while t < hi:
            frozen = mode.copy()
            events = _events(plan, f, mode)

            def fun(
                tt: float,
                yy: Array,
                frozen: NDArray[np.int64] = frozen,
                f: Callable[[float], Array] = f,
            ) -> Array:
                return rhs(arm, drive, yy, f(tt), gamma, frozen)

            sol = solve_ivp(
                fun,
                (t, hi),
                y,
                method=method,
                rtol=rtol,
                atol=atol,
                events=events,
                dense_output=True,
            )
            if sol.status < 0:
                raise SimulationError(
                    f"the analytic integration failed at t = {sol.t[-1]:.6g} s: {sol.message}"
                )
            nfev += sol.nfev
            t_end = float(sol.t[-1])
            # The run's last sample may lie a rounding hair after its end (sums of durations):
            # it is the end state.
            slack = ROUNDING * max(1.0, t_end) if t_end >= end else 0.0
            sel = np.flatnonzero((t_out > t) & (t_out <= t_end + slack))
            if sel.size:
                Y[sel] = sol.sol(np.minimum(t_out[sel], t_end)).T
            lo_m, hi_m = max(t, 0.0), min(t_end, T)
            if hi_m > lo_m:
                saturated += (mode != 0) * (hi_m - lo_m)
            y = sol.y[:, -1].copy()
            if sol.status == 1:  # a clip switch: flip every joint whose event fired here
                for e, (joint, new_mode) in enumerate(_event_targets(mode)):
                    te = sol.t_events[e]
                    if te.size and abs(te[0] - t_end) <= 1e-12 * max(1.0, t_end):
                        mode[joint] = new_mode
                        switches.append((t_end, joint + 1, new_mode))
                if len(switches) > MAX_SWITCHES:
                    raise SimulationError(
                        f"more than {MAX_SWITCHES} torque-clip switches: the limit chatters"
                    )
            t = t_end
    if not np.all(np.isfinite(Y)):
        raise SimulationError("the analytic integration diverged or left samples unfilled")
    q, theta, _qd, thetad = split_state(Y)
    c_out = command.values(t_out)
    u = unclipped_motor_torque(drive, Y, c_out, gamma)
    settings = {
        "method": method,
        "rtol": rtol,
        "atol": atol,
        "equations": "derived",
        "clip": "events",
        "sample_period_s": sample_period_s,
        "rhs_evaluations": nfev,
        "switches": len(switches),
        **plan.drive_settings(),
        "scipy_version": scipy.__version__,
    }
    series = DriveSeries(
        theta, thetad, u, motor_torque(drive, u), drive.tau_max, drive.speed_max, saturated
    )
    return SimulationResult(
        engine,
        plan.scenario,
        T,
        t_out,
        plan.p_cmd(t_out),
        forward(arm, q),
        c_out[:, 0:3],
        q,
        settings,
        series,
    )

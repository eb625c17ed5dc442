"""Analytic engine: the arm's equations of motion integrated by an adaptive solver, beside MuJoCo.

State y = (θ, θ̇). The drives follow :func:`agrosim.physics.drives.drive_torque`; the command is
the plan's, evaluated at the integrator's own times (no held controls), and the integration is
split at the command's breakpoints, where the commanded acceleration jumps, so that the adaptive
high-order method (DOP853) never steps across a discontinuity.

An adaptive solver on a stiff arm takes about one step per radian of its fastest mode
(:data:`agrosim.choices.ADAPTIVE_RADIANS_PER_STEP`): before integrating, the steps are predicted
from the plan's fastest mode and the run is refused above the step limit, as it is above the
memory limit (:mod:`agrosim.scenario.budget`).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import scipy
from scipy.integrate import solve_ivp
from scipy.interpolate import PPoly

from agrosim import choices
from agrosim.choices import Equations
from agrosim.control.command import INTERPOLANT_BYTES, INTERPOLATION_STEP_S
from agrosim.engines.base import BatchResult, Case, EngineBase, SimulationResult
from agrosim.engines.sampling import sample_times
from agrosim.errors import ScenarioError, SimulationError
from agrosim.physics.drives import drive_torque
from agrosim.physics.dynamics import terms
from agrosim.physics.kinematics import forward
from agrosim.plan import Outline, as_plan
from agrosim.scenario.budget import check_memory, check_steps, format_count

SAMPLE_OUT_BYTES = 1000
"""Memory per output sample [bytes]: the result's arrays, the command and P sampled there, the
solver's output at the sample and the summary's temporaries."""


@dataclass
class AnalyticEngine(EngineBase):
    """The analytic model under scipy's DOP853 (adaptive step, tight tolerances)."""

    name: ClassVar[str] = "analytic"
    equations: Equations = choices.DEFAULT_EQUATIONS
    """``derived`` (verified) or ``printed`` (eqs 1–3 as the paper prints them)."""
    sample_period_s: float = choices.SAMPLE_PERIOD_S
    """Output spacing [s]."""
    rtol: float = choices.ANALYTIC_RTOL
    """Relative tolerance of the integrator."""
    atol: float = choices.ANALYTIC_ATOL
    """Absolute tolerance of the integrator [rad], [rad/s]."""

    def __post_init__(self) -> None:
        choices.EQUATIONS.check(self.equations)

    def describe(self) -> str:  # noqa: D102
        return f"DOP853, {self.equations} equations"

    def simulate_batch(self, cases: Sequence[Case]) -> BatchResult:
        """Every case one after the other (this engine is the reference, not the fast one)."""
        return BatchResult.from_results([self.simulate(c) for c in cases])

    def predicted_steps(self, plan: Outline) -> float:
        """Steps DOP853 will need, at least about: |λ| (T + tail) / radians per step."""
        return plan.modes.fastest_rate_per_s * plan.end_time_s / choices.ADAPTIVE_RADIANS_PER_STEP

    def memory_bytes(self, plan: Outline) -> float:
        """Estimated peak memory of one run [bytes].

        Per sample, and per node of the largest piece's command interpolant.
        """
        edges = [0.0, *[b for b in plan.reference.breakpoints_s if b < plan.end_time_s]]
        edges.append(plan.end_time_s)
        longest = max(hi - lo for lo, hi in itertools.pairwise(edges))
        nsample = plan.end_time_s / self.sample_period_s + 1
        return nsample * SAMPLE_OUT_BYTES + (longest / INTERPOLATION_STEP_S + 4) * INTERPOLANT_BYTES

    def check(self, case: Case) -> None:  # noqa: D102
        plan = as_plan(case)
        s, modes = plan.scenario, plan.modes
        check_steps(
            self.predicted_steps(plan),
            f"the adaptive analytic engine on {s.name} (fastest mode |λ| = "
            f"{modes.fastest_rate_per_s:.4g} 1/s over {plan.end_time_s:.4g} s)",
        )
        check_memory(
            self.memory_bytes(plan),
            f"the adaptive analytic engine on {s.name} "
            f"({format_count(plan.end_time_s / self.sample_period_s + 1)} samples)",
        )

    def simulate(self, case: Case) -> SimulationResult:
        """Simulate one case; returns its time series."""
        plan = as_plan(case)
        s = plan.scenario
        self.check(plan)
        arm, k, c = plan.arm, plan.stiffness_nm_per_rad, plan.damping_nms_per_rad
        if self.equations == "printed" and s.payload_kg:
            raise ScenarioError(
                "the printed equations (1)-(3) assume the paper's links; use the derived "
                "equations with a payload"
            )
        t_out = sample_times(plan.end_time_s, self.sample_period_s)
        p_cmd = plan.p_cmd(t_out)
        drive = plan.command
        q_cmd, _ = drive.sample(t_out)
        command: PPoly | None = None  # the current piece's interpolant (set per segment below)
        equations = self.equations

        def rhs(t: float, y: np.ndarray) -> np.ndarray:
            q, qd = y[:3], y[3:]
            qc, qdc = np.split(command(t), 2)  # type: ignore[misc]
            tau = drive_torque(q, qd, qc, qdc, k, c, s.damper)
            M, h, G = terms(arm, q, qd, equations)
            return np.concatenate([qd, np.linalg.solve(M, tau - h - G)])

        y = np.concatenate([plan.q0, np.zeros(3)])
        edges = [0.0, *[b for b in drive.breakpoints_s if b < plan.end_time_s], plan.end_time_s]
        q_out = np.empty_like(q_cmd)
        q_out[0] = plan.q0
        nfev = 0
        for lo, hi in itertools.pairwise(edges):
            if hi <= lo:
                continue
            sel = np.flatnonzero((t_out > lo) & (t_out < hi - 1e-12))
            t_eval = np.append(t_out[sel], hi)  # the segment's end carries the state on
            command = drive.segment_interpolant(lo, hi)
            sol = solve_ivp(
                rhs, (lo, hi), y, method="DOP853", t_eval=t_eval, rtol=self.rtol, atol=self.atol
            )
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
            "rtol": self.rtol,
            "atol": self.atol,
            "equations": self.equations,
            "sample_period_s": self.sample_period_s,
            "rhs_evaluations": nfev,
            **plan.drive_settings(),
            "scipy_version": scipy.__version__,
        }
        return SimulationResult(
            self.name, s, plan.duration_s, t_out, p_cmd, forward(arm, q_out), q_cmd, q_out, settings
        )

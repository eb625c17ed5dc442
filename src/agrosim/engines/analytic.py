"""Analytic engine: the arm's equations of motion integrated by an adaptive solver, beside MuJoCo.

State y = (θ, θ̇) with the paper's drive, (q, θ, q̇, θ̇) with a two-inertia drive
(:mod:`agrosim.engines.adaptive_two_inertia`, ``solve_ivp`` with the torque clip's switches as
events). The paper's drives follow :func:`agrosim.physics.drives.drive_torque`; the command is
the plan's, evaluated at the integrator's own times (no held controls: the Chebyshev cells of
:meth:`~agrosim.control.command.DriveCommand.interpolant`, exact to rounding), and the
integration is split at the command's breakpoints, where the commanded acceleration jumps, so
that the adaptive high-order method (DOP853) never steps across a discontinuity.

Two implementations of the same method and step control for the paper's drive: ``compiled``
(the default, :mod:`agrosim.engines.kernel_dop853`: the batched engine's compiled right-hand side
under a numba DOP853, landing on every output sample, the cells as a piecewise polynomial) and
``scipy`` (``solve_ivp``'s DOP853 on the right-hand side of :mod:`agrosim.physics`, in Python,
about 50 times slower). Each checks the other (``tests/test_engines.py``); both are independent
of MuJoCo.

An adaptive solver on a stiff arm takes about one step per radian of its fastest mode
(:data:`agrosim.choices.ADAPTIVE_RADIANS_PER_STEP`): before integrating, the steps are predicted
from the plan's fastest mode and the run is refused above the step limit, as it is above the
memory limit (:mod:`agrosim.scenario.budget`).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from agrosim import choices
from agrosim.choices import AdaptiveSolver, Equations
from agrosim.control.command import interpolant_bytes
from agrosim.engines.base import BatchResult, Case, EngineBase, SimulationResult
from agrosim.engines.sampling import sample_times
from agrosim.errors import ScenarioError, SimulationError
from agrosim.physics.drives import drive_torque
from agrosim.physics.dynamics import terms
from agrosim.physics.kinematics import forward
from agrosim.plan import Outline, Plan, as_plan
from agrosim.scenario.budget import check_memory, check_steps, format_count

Array = NDArray[np.float64]
PieceOut = tuple[Array, int]
"""The states at a piece's output times (n, 6), and the right-hand-side evaluations taken."""
Piece = Callable[[float, float, Array, Array], PieceOut]
"""Integrates one smooth piece of the command: (start [s], end [s], state at the start, output
times) → :data:`PieceOut`."""

SAMPLE_OUT_BYTES = 1000
"""Memory per output sample [bytes]: the result's arrays, the command and P sampled there, the
solver's output at the sample and the summary's temporaries."""


@dataclass
class AnalyticEngine(EngineBase):
    """The analytic model under DOP853 (adaptive step, tight tolerances), compiled or scipy's."""

    name: ClassVar[str] = "analytic"
    equations: Equations = choices.DEFAULT_EQUATIONS
    """``derived`` (verified) or ``printed`` (eqs 1–3 as the paper prints them)."""
    sample_period_s: float = choices.SAMPLE_PERIOD_S
    """Output spacing [s]."""
    rtol: float = choices.ANALYTIC_RTOL
    """Relative tolerance of the integrator."""
    atol: float = choices.ANALYTIC_ATOL
    """Absolute tolerance of the integrator [rad], [rad/s]."""
    solver: AdaptiveSolver = choices.DEFAULT_ADAPTIVE_SOLVER
    """``compiled`` (numba) or ``scipy`` (``solve_ivp``): the same DOP853 (the paper's drive;
    a two-inertia drive runs under ``solve_ivp`` with its clip's switches as events)."""
    method: choices.AdaptiveMethod = choices.ADAPTIVE_METHOD.default  # type: ignore[assignment]
    """``solve_ivp`` method of two-inertia runs (``LSODA`` or ``Radau`` for very stiff motor
    loops, where DOP853's cost grows with the loop's bandwidth); the paper's drive uses DOP853."""

    def __post_init__(self) -> None:
        choices.EQUATIONS.check(self.equations)
        choices.ADAPTIVE_SOLVER.check(self.solver)
        choices.ADAPTIVE_METHOD.check(self.method)

    def describe(self) -> str:  # noqa: D102
        return f"DOP853 ({self.solver}), {self.equations} equations"

    def simulate_batch(self, cases: Sequence[Case]) -> BatchResult:
        """Every case one after the other (this engine is the reference, not the fast one)."""
        return BatchResult.from_results([self.simulate(c) for c in cases])

    def predicted_steps(self, plan: Outline) -> float:
        """Steps DOP853 will need, at least about: |λ| (T + tail) / radians per step."""
        return plan.modes.fastest_rate_per_s * plan.end_time_s / choices.ADAPTIVE_RADIANS_PER_STEP

    def memory_bytes(self, plan: Outline) -> float:
        """Estimated peak memory of one run [bytes].

        Per sample, and per node of the largest piece's command interpolant (its 6 channels, 9
        for a two-inertia drive).
        """
        edges = [0.0, *[b for b in plan.reference.breakpoints_s if b < plan.end_time_s]]
        edges.append(plan.end_time_s)
        longest = max(hi - lo for lo, hi in itertools.pairwise(edges))
        nsample = plan.end_time_s / self.sample_period_s + 1
        channels = 6 if plan.two_inertia is None else 9
        return nsample * SAMPLE_OUT_BYTES + interpolant_bytes(longest, channels)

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
        arm = plan.arm
        if self.equations == "printed" and s.payload_kg:
            raise ScenarioError(
                "the printed equations (1)-(3) assume the paper's links; use the derived "
                "equations with a payload"
            )
        if plan.two_inertia is not None:
            from agrosim.engines.adaptive_two_inertia import simulate_two_inertia

            if self.equations == "printed":
                raise ScenarioError(
                    "a two-inertia drive runs on the derived equations; drop --equations printed"
                )
            return simulate_two_inertia(
                self.name, plan, self.sample_period_s, self.rtol, self.atol, self.method
            )
        t_out = sample_times(plan.end_time_s, self.sample_period_s)
        p_cmd = plan.p_cmd(t_out)
        drive = plan.command
        q_cmd, _ = drive.sample(t_out)
        y = np.concatenate([plan.q0, np.zeros(3)])
        edges = [0.0, *[b for b in drive.breakpoints_s if b < plan.end_time_s], plan.end_time_s]
        q_out = np.empty_like(q_cmd)
        q_out[0] = plan.q0
        piece = self._compiled_piece(plan) if self.solver == "compiled" else self._scipy_piece(plan)
        nfev = 0
        for lo, hi in itertools.pairwise(edges):
            if hi <= lo:
                continue
            sel = np.flatnonzero((t_out > lo) & (t_out < hi - 1e-12))
            t_eval = np.append(t_out[sel], hi)  # the segment's end carries the state on
            ys, n = piece(lo, hi, y, t_eval)
            nfev += n
            q_out[sel] = ys[:-1, :3]
            y = ys[-1].copy()
            at_end = np.flatnonzero(np.abs(t_out - hi) <= 1e-12)
            q_out[at_end] = y[:3]
        if not np.all(np.isfinite(q_out)):
            raise SimulationError("the analytic integration diverged (non-finite state)")
        settings = {
            "method": "DOP853",
            "solver": self.solver,
            "rtol": self.rtol,
            "atol": self.atol,
            "equations": self.equations,
            "sample_period_s": self.sample_period_s,
            "rhs_evaluations": nfev,
            **plan.drive_settings(),
            "scipy_version": _scipy_version(),
        }
        return SimulationResult(
            self.name, s, plan.duration_s, t_out, p_cmd, forward(arm, q_out), q_cmd, q_out, settings
        )

    def _scipy_piece(self, plan: Plan) -> Piece:
        """One piece under ``solve_ivp``'s DOP853, the right-hand side in Python."""
        from scipy.integrate import solve_ivp

        s, arm = plan.scenario, plan.arm
        k, c = plan.stiffness_nm_per_rad, plan.damping_nms_per_rad
        equations = self.equations

        def piece(lo: float, hi: float, y0: Array, t_eval: Array) -> PieceOut:
            command = plan.command.interpolant(lo, hi)

            def rhs(t: float, y: Array) -> Array:
                q, qd = y[:3], y[3:]
                qc, qdc = np.split(command(t), 2)
                tau = drive_torque(q, qd, qc, qdc, k, c, s.damper)
                M, h, G = terms(arm, q, qd, equations)
                return np.concatenate([qd, np.linalg.solve(M, tau - h - G)])

            sol = solve_ivp(
                rhs, (lo, hi), y0, method="DOP853", t_eval=t_eval, rtol=self.rtol, atol=self.atol
            )
            if not sol.success:
                raise SimulationError(
                    f"the analytic integration failed between t = {lo:.6g} s and "
                    f"{hi:.6g} s: {sol.message}"
                )
            return sol.y.T, int(sol.nfev)

        return piece

    def _compiled_piece(self, plan: Plan) -> Piece:
        """One piece under the compiled DOP853 (:mod:`agrosim.engines.kernel_dop853`)."""
        from agrosim.engines import kernel_dop853
        from agrosim.engines.rk4 import case_parameters

        tableau = kernel_dop853.scipy_tableau()
        n = tableau.N_STAGES
        A, B, C = tableau.A[:n, :n].copy(), tableau.B.copy(), tableau.C[:n].copy()
        E3, E5 = tableau.E3.copy(), tableau.E5.copy()
        p = case_parameters(plan.arm, plan.stiffness_nm_per_rad, plan.damping_nms_per_rad, plan)
        printed = self.equations == "printed"

        def piece(lo: float, hi: float, y0: Array, t_eval: Array) -> PieceOut:
            x, cc = plan.command.piece_polynomial(lo, hi)
            out = np.empty((t_eval.size, 6))
            status, nfev, _, t = kernel_dop853.integrate_piece(
                p,
                printed,
                np.ascontiguousarray(y0, dtype=float),
                float(lo),
                float(hi),
                np.ascontiguousarray(t_eval, dtype=float),
                np.ascontiguousarray(x, dtype=float),
                np.ascontiguousarray(cc, dtype=float),
                self.rtol,
                self.atol,
                A,
                B,
                C,
                E3,
                E5,
                out,
            )
            if status != kernel_dop853.OK:
                why = (
                    "its step became too small"
                    if status == kernel_dop853.TOO_SMALL_STEP
                    else ("the state became non-finite")
                )
                raise SimulationError(
                    f"the analytic integration failed at t = {t:.6g} s (between {lo:.6g} s and "
                    f"{hi:.6g} s): {why}"
                )
            return out, int(nfev)

        return piece


def _scipy_version() -> str:
    import scipy

    return str(scipy.__version__)

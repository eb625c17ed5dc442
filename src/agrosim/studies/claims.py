"""The paper's qualitative claims, each judged against numbers, and the error's decomposition.

The paper says: the largest error is along z; errors grow with speed; the z error is mostly the
static deflection of the drives; the growth with speed comes from inertial forces; at start and
braking damped natural oscillations appear. :func:`judge_claims` checks each on simulated runs,
with the quasi-static decomposition of the error (:func:`static_error`,
:func:`quasi_steady_error`), the ring after braking fitted by damped sinusoids and the arm's
linearised modes (:func:`agrosim.studies.ringing.ring_after_motion`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from agrosim.choices import RING_MATCH_TOLERANCE
from agrosim.control.compensation import effective_drive
from agrosim.control.schedule import scenario_shaping
from agrosim.engines.base import SimulationResult
from agrosim.model import ArmParameters
from agrosim.physics.dynamics import gravity, mass_matrix, velocity_terms
from agrosim.physics.equilibrium import static_equilibrium
from agrosim.physics.kinematics import forward, jacobian
from agrosim.scenario import TABLE1_VARIANTS, Scenario
from agrosim.scenario.path import Reference
from agrosim.studies.ringing import Ring, ring_after_motion

AXES = "xyz"


@dataclass(frozen=True)
class Claim:
    """One claim of the paper, its verdict and the numbers behind it."""

    claim: str
    """The claim, in the paper's sense."""
    holds: dict[str, bool]
    """Whether it holds, per variant (or for ``all`` when judged as a whole)."""
    evidence: str
    """The measured numbers, in words."""

    @property
    def verdict(self) -> str:
        """``holds``, ``does not hold``, or ``holds for I only`` and the like."""
        held = [v for v, ok in self.holds.items() if ok]
        if not held:
            return "does not hold"
        if len(held) == len(self.holds):
            return "holds"
        return f"holds for {' and '.join(held)} only"


def _mm(x: float) -> str:
    return f"{1e3 * x:.3f}"


def _reference(arm: ArmParameters, s: Scenario) -> Reference:
    """The motion the scenario's plan commands: its path, time law shaped if it has a shaper."""
    return scenario_shaping(s, arm)[0]


def static_error(arm: ArmParameters, s: Scenario, t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Quasi-static error along the path: P at static equilibrium minus its command, (n, 3) [m].

    This is the error the drives' compliance would leave at zero speed — the paper's "static
    deflection". The path is timed as the scenario's plan times it (shaped, if it has a shaper).
    """
    p_cmd, q_cmd, _, _ = _reference(arm, s).at(arm, t)
    k, _ = s.drive_parameters(arm)
    return forward(arm, static_equilibrium(arm, q_cmd, k)) - p_cmd


def quasi_steady_error(
    arm: ArmParameters, s: Scenario, t: NDArray[np.float64]
) -> dict[str, NDArray[np.float64]]:
    """The error the drives would show if they deflected instantly, split by cause, (n, 3) [m].

    Along the reference the drives must supply τ = G + (M q̈ + h) + τ_c, where τ_c = c q̇ for
    the ``absolute`` damper (it brakes the link against the ground) and ≈ 0 for ``relative``
    (it acts on the lag only). Each part deflects the drives by K⁻¹τ and moves P by −J K⁻¹τ.
    The reference is the one the scenario's plan commands (shaped, if it has a shaper).
    """
    _, q, qd, qdd = _reference(arm, s).at(arm, t)
    k, c = s.drive_parameters(arm)
    J = jacobian(arm, q)
    inertial = np.einsum("nij,nj->ni", mass_matrix(arm, q), qdd) + velocity_terms(arm, q, qd)
    damper = c * qd if s.damper == "absolute" else np.zeros_like(qd)
    parts = {"gravity": gravity(arm, q), "inertia": inertial, "damper": damper}
    return {name: -np.einsum("nij,nj->ni", J, tau / k) for name, tau in parts.items()}


def braking_ring(arm: ArmParameters, run: SimulationResult) -> Ring:
    """The ring after ``run``'s motion, fitted, beside the linearised modes of its plant there."""
    k, c = effective_drive(run.scenario, arm)
    plant = arm.with_payload(run.scenario.payload_kg) if run.scenario.payload_kg else arm
    return ring_after_motion(run, plant, k, c)


def judge_claims(
    arm: ArmParameters, runs: dict[str, SimulationResult], ring: Ring | None = None
) -> list[Claim]:
    """Each qualitative claim of the paper judged on the Table 1 runs (one per variant).

    ``ring`` is variant III's ring after braking (:func:`braking_ring`), if already fitted.
    """
    out = []
    maxima = {v: r.max_abs_error_m(r.duration_s) for v, r in runs.items()}
    largest = {v: AXES[int(np.argmax(m))] for v, m in maxima.items()}
    out.append(
        Claim(
            "In every variant the largest error is along z",
            {"all": all(a == "z" for a in largest.values())},
            "largest axis per variant: "
            + ", ".join(f"{v}: {a} ({_mm(maxima[v].max())} mm)" for v, a in largest.items()),
        )
    )
    dz = [maxima[v][2] for v in TABLE1_VARIANTS]
    out.append(
        Claim(
            "Errors grow with speed (max Δp_z: I < II < III)",
            {"all": bool(dz[0] < dz[1] < dz[2])},
            "max |Δp_z| = " + " / ".join(f"{_mm(x)}" for x in dz) + " mm",
        )
    )
    statics, inertia, damper = {}, {}, {}
    for v, r in runs.items():
        sel = r.t <= r.duration_s
        statics[v] = np.abs(static_error(arm, r.scenario, r.t[sel])[:, 2]).max()
        parts = quasi_steady_error(arm, r.scenario, r.t[sel])
        inertia[v] = np.abs(parts["inertia"][:, 2]).max()
        damper[v] = np.abs(parts["damper"][:, 2]).max()
    share = {v: statics[v] / maxima[v][2] for v in runs}
    out.append(
        Claim(
            "The z error is caused mostly by the static deflection of the drives",
            {v: bool(share[v] >= 0.5) for v in runs},
            "static |Δp_z| / max |Δp_z|: "
            + ", ".join(
                f"{v}: {_mm(statics[v])} / {_mm(maxima[v][2])} mm = {100 * share[v]:.0f} %"
                for v in runs
            ),
        )
    )
    out.append(
        Claim(
            "The growth with speed comes mainly from larger inertial forces",
            {
                "all": bool(
                    inertia["III"] > damper["III"] and inertia["I"] < inertia["II"] < inertia["III"]
                )
            },
            "quasi-steady z error from inertia vs from the damper: "
            + ", ".join(f"{v}: {_mm(inertia[v])} vs {_mm(damper[v])} mm" for v in runs),
        )
    )
    r = runs["III"]
    s = r.scenario
    ta, T = s.path.profile.breakpoints_s[0], r.duration_s  # ramp of the unshaped path
    # Quasi-steady error: the exact static deflection plus the linearised inertial and damper
    # parts; what remains is the transient the paper calls damped natural oscillations.
    parts = quasi_steady_error(arm, s, r.t)
    residual = r.error - (static_error(arm, s, r.t) + parts["inertia"] + parts["damper"])
    cruise = (r.t > ta + 0.1) & (r.t < s.duration_s - ta)
    start = r.t <= ta + 0.1
    tail = r.t > T
    amp = {
        name: np.abs(residual[m]).max()
        for name, m in (("start", start), ("cruise", cruise), ("tail", tail))
    }
    ring = ring if ring is not None else braking_ring(arm, r)
    main = ring.by_amplitude[0]
    lin = ring.nearest_linear(main)
    gap = abs(main.frequency_hz - lin.f_d_hz) / lin.f_d_hz
    axis = int(np.argmax(np.abs(residual[tail]).max(axis=0)))
    half = r.t[tail].size // 2
    decays = bool(
        np.abs(residual[tail][half:, axis]).max() < 0.5 * np.abs(residual[tail][:half, axis]).max()
    )
    ok = amp["cruise"] < 0.5 * min(amp["start"], amp["tail"]) and gap <= RING_MATCH_TOLERANCE
    ok = ok and decays and main.decay_per_s > 0
    others = ", ".join(
        f"{m.frequency_hz:.2f} Hz (ζ = {m.zeta:.2f}, {_mm(m.amplitude_norm)} mm)"
        for m in ring.by_amplitude[1:]
    )
    out.append(
        Claim(
            "In steady motion the error follows the configuration; at start and braking "
            "damped natural oscillations appear",
            {"all": bool(ok)},
            f"variant III, error minus its quasi-steady part: max {_mm(amp['start'])} mm at "
            f"start, {_mm(amp['cruise'])} mm in cruise, {_mm(amp['tail'])} mm after braking;"
            f" after braking it rings at {main.frequency_hz:.3f} Hz with ζ = {main.zeta:.3f} "
            f"({_mm(main.amplitude_norm)} mm; a {len(ring.fit.modes)}-mode damped-sine fit of "
            f"Δp, also {others}) against the linearised end pose's damped mode of "
            f"{lin.f_d_hz:.3f} Hz (ζ = {lin.zeta:.3f}), and it "
            f"{'decays' if decays else 'does not decay'}",
        )
    )
    return out

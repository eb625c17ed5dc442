"""The reproduction study: the paper's published maxima against every open modelling choice.

The paper reports max |Δp_z| = 5.836 mm (variant I), 23 mm (II) and 45 mm (III). The choices it
leaves open (DIGEST.md, last section) are crossed in a full factorial and each combination's three
maxima are compared with the paper's; then one-parameter scans look for a value that would
reconcile them. All runs use the batched analytic engine (verified against MuJoCo and scipy in the
test suite), so the whole factorial takes seconds.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agrosim.dynamics import gravity_jacobian, mass_matrix
from agrosim.engines.batch import simulate_batch
from agrosim.equilibrium import static_equilibrium
from agrosim.kinematics import forward
from agrosim.model import ArmParameters
from agrosim.scenario import TABLE1_VARIANTS, Scenario, variant

PAPER_MAX_DZ_M = {"I": 5.836e-3, "II": 0.023, "III": 0.045}
"""The paper's max Δp_z per variant [m] (section "Wnioski")."""
REPRODUCTION_TOLERANCE = 0.05
"""Relative difference under which a published maximum counts as reproduced."""

CHOICES: dict[str, tuple[str, ...]] = {
    "damping": ("relative", "absolute"),
    "profile": ("trapezoid", "sine"),
    "branch": ("up", "down"),
    "initial": ("equilibrium", "undeflected"),
    "equations": ("derived", "printed"),
}
"""The open modelling choices and their options (``equations`` is not a scenario field)."""


@dataclass(frozen=True)
class ChoiceResult:
    """One combination of choices and its three maxima against the paper."""

    choice: dict[str, str]
    max_dz_m: tuple[float, float, float]
    """max |Δp_z| over the motion for variants I, II, III [m]."""
    max_abs_m: tuple[tuple[float, float, float], ...]
    """max |Δp| per axis over the motion, per variant [m]."""

    @property
    def rel_diff(self) -> tuple[float, float, float]:
        """(ours − paper) / paper per variant."""
        return tuple(  # type: ignore[return-value]
            (ours - PAPER_MAX_DZ_M[v]) / PAPER_MAX_DZ_M[v]
            for ours, v in zip(self.max_dz_m, TABLE1_VARIANTS, strict=True)
        )

    @property
    def worst_rel(self) -> float:
        """Largest |relative difference| over the three variants."""
        return max(abs(r) for r in self.rel_diff)

    @property
    def reproduces(self) -> bool:
        """All three maxima within :data:`REPRODUCTION_TOLERANCE`."""
        return self.worst_rel <= REPRODUCTION_TOLERANCE


def _run(arm: ArmParameters, bases: list[Scenario], equations: str) -> list[NDArray[np.float64]]:
    cases = [replace(variant(v), **_fields(b)) for b in bases for v in TABLE1_VARIANTS]
    r = simulate_batch(cases, arm, equations=equations)  # type: ignore[arg-type]
    n = len(TABLE1_VARIANTS)
    return [r.max_abs_error_motion_m[i * n : (i + 1) * n] for i in range(len(bases))]


def _fields(s: Scenario) -> dict[str, Any]:
    keys = (
        "damping",
        "profile",
        "branch",
        "initial",
        "stiffness_nm_per_rad",
        "damping_nms_per_rad",
    )
    return {k: getattr(s, k) for k in keys}


def choice_study(arm: ArmParameters) -> list[ChoiceResult]:
    """Every combination of :data:`CHOICES`, best first."""
    names = [k for k in CHOICES if k != "equations"]
    combos = [
        dict(zip(names, values, strict=True))
        for values in itertools.product(*(CHOICES[k] for k in names))
    ]
    results = []
    for equations in CHOICES["equations"]:
        maxima = _run(arm, [Scenario(**c) for c in combos], equations)  # type: ignore[arg-type]
        for c, m in zip(combos, maxima, strict=True):
            results.append(
                ChoiceResult(
                    {**c, "equations": equations},
                    tuple(float(x) for x in m[:, 2]),  # type: ignore[arg-type]
                    tuple(tuple(float(x) for x in row) for row in m),  # type: ignore[misc]
                )
            )
    return sorted(results, key=lambda r: r.worst_rel)


def scan(
    arm: ArmParameters, base: Scenario, equations: str, field: str, values: NDArray[np.float64]
) -> list[ChoiceResult]:
    """The three maxima for each value of one scenario field, the rest as in ``base``."""
    bases = [replace(base, **{field: float(x)}) for x in values]  # type: ignore[arg-type]
    maxima = _run(arm, bases, equations)
    out = []
    for b, m in zip(bases, maxima, strict=True):
        choice = {k: str(getattr(b, k)) for k in CHOICES if k != "equations"}
        choice |= {
            "equations": equations,
            "stiffness_nm_per_rad": f"{b.stiffness_nm_per_rad}",
            "damping_nms_per_rad": f"{b.damping_nms_per_rad}",
        }
        out.append(
            ChoiceResult(
                choice,
                tuple(float(v) for v in m[:, 2]),  # type: ignore[arg-type]
                tuple(tuple(float(v) for v in row) for row in m),  # type: ignore[misc]
            )
        )
    return out


def static_error(arm: ArmParameters, s: Scenario, t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Quasi-static error along the path: P at static equilibrium minus its command, (n, 3) [m].

    This is the error the drives' compliance would leave at zero speed — the paper's "static
    deflection".
    """
    p_cmd, q_cmd, _, _ = s.reference(arm, t)
    k, _ = s.drive_parameters(arm)
    return forward(arm, static_equilibrium(arm, q_cmd, k)) - p_cmd


def modal_frequencies(
    arm: ArmParameters, s: Scenario, q: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Damped natural frequencies [Hz] and damping ratios of the arm linearised at rest at ``q``.

    The state matrix [[0, I], [−M⁻¹K, −M⁻¹C]] with K = diag(k) + ∂G/∂θ and C = diag(c) gives
    eigenvalues λ = −ζω ± iω√(1 − ζ²).
    """
    k, c = s.drive_parameters(arm)
    M = mass_matrix(arm, q)
    K = np.diag(k) + gravity_jacobian(arm, q)
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-Minv @ K, -Minv @ np.diag(c)]])
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 0]
    order = np.argsort(lam.imag)
    lam = lam[order]
    return lam.imag / (2 * np.pi), -lam.real / np.abs(lam)


def quasi_steady_error(
    arm: ArmParameters, s: Scenario, t: NDArray[np.float64]
) -> dict[str, NDArray[np.float64]]:
    """The error the drives would show if they deflected instantly, split by cause, (n, 3) [m].

    Along the reference the drives must supply τ = G + (M q̈ + h) + τ_c, where τ_c = c q̇ for
    the ``absolute`` damper (it brakes the link against the ground) and ≈ 0 for ``relative``
    (it acts on the lag only). Each part deflects the drives by K⁻¹τ and moves P by −J K⁻¹τ.
    """
    from agrosim.dynamics import gravity, velocity_terms
    from agrosim.kinematics import jacobian

    _, q, qd, qdd = s.reference(arm, t)
    k, c = s.drive_parameters(arm)
    J = jacobian(arm, q)
    inertial = np.einsum("nij,nj->ni", mass_matrix(arm, q), qdd) + velocity_terms(arm, q, qd)
    damper = c * qd if s.damping == "absolute" else np.zeros_like(qd)
    parts = {"gravity": gravity(arm, q), "inertia": inertial, "damper": damper}
    return {name: -np.einsum("nij,nj->ni", J, tau / k) for name, tau in parts.items()}


def dominant_frequency_hz(t: NDArray[np.float64], x: NDArray[np.float64]) -> float:
    """Frequency of an oscillating signal from its mean zero-crossing spacing [Hz]."""
    x = x - np.mean(x)
    crossings = np.flatnonzero(np.signbit(x[:-1]) != np.signbit(x[1:]))
    if crossings.size < 3:
        return float("nan")
    # Linear interpolation of each crossing time.
    tc = t[crossings] - x[crossings] * (t[crossings + 1] - t[crossings]) / (
        x[crossings + 1] - x[crossings]
    )
    return float(1.0 / (2.0 * np.mean(np.diff(tc))))

"""The paper's published maxima against every open modelling choice, and a fit of the drives.

The paper reports max |Δp_z| = 5.836 mm (variant I), 23 mm (II) and 45 mm (III)
(:data:`agrosim.choices.PAPER_MAX_DZ_M`). The choices it leaves open
(:data:`agrosim.choices.MODELLING_CHOICES`) are crossed in a full factorial and each
combination's three maxima are compared with the paper's; a fit of k and c then looks for drive
values that would reconcile them. All runs use the batched analytic engine (verified against
MuJoCo and scipy in the test suite), so the whole factorial takes seconds.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agrosim.choices import (
    EQUATIONS,
    MODELLING_CHOICES,
    MOTION_MAXIMA_TAIL_S,
    PAPER_MAX_DZ_M,
    REPRODUCTION_TOLERANCE,
    Equations,
)
from agrosim.engines.rk4 import Rk4Engine
from agrosim.plan import build_plan
from agrosim.scenario import TABLE1_VARIANTS, Scenario, variant

SCENARIO_FACTORS = tuple(c for c in MODELLING_CHOICES if c is not EQUATIONS)
"""The factorial's choices that are scenario fields (``equations`` selects the engine's)."""
FIT_START = (50000.0, 800.0)
"""Starting point of the fit: k [N·m/rad], c [N·m·s/rad]."""


@dataclass(frozen=True)
class ChoiceResult:
    """One combination of choices and its three maxima against the paper."""

    choice: dict[str, Any]
    """The modelling choices (and, for a fit, the drive values) of this combination."""
    max_dz_m: tuple[float, float, float]
    """max |Δp_z| over the motion for variants I, II, III [m]."""
    max_abs_m: tuple[tuple[float, float, float], ...]
    """max |Δp| per axis over the motion, per variant [m]."""
    max_norm_m: tuple[float, float, float]
    """max ‖Δp‖ (distance from the commanded point) over the motion, per variant [m]."""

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
        """All three maxima within :data:`agrosim.choices.REPRODUCTION_TOLERANCE`."""
        return self.worst_rel <= REPRODUCTION_TOLERANCE


def table1_maxima(
    model: str | Path | None, bases: list[Scenario], equations: Equations
) -> list[NDArray[np.float64]]:
    """Per base scenario's choices, (3 variants, 4): max |Δp| x, y, z and max ‖Δp‖ over the motion.

    Only maxima over the motion are kept, so the runs stop at T + :data:`MOTION_MAXIMA_TAIL_S`.
    """
    keys = [c.name for c in SCENARIO_FACTORS] + ["stiffness_nm_per_rad", "damping_nms_per_rad"]
    cases = [
        build_plan(
            replace(variant(v, tail_s=MOTION_MAXIMA_TAIL_S), **{k: getattr(b, k) for k in keys}),
            model,
        )
        for b in bases
        for v in TABLE1_VARIANTS
    ]
    r = Rk4Engine(equations=equations).simulate_batch(cases)
    m = np.column_stack([r.max_abs_error_motion_m, r.max_norm_error_motion_m])
    n = len(TABLE1_VARIANTS)
    return [m[i * n : (i + 1) * n] for i in range(len(bases))]


def _result(choice: dict[str, Any], m: NDArray[np.float64]) -> ChoiceResult:
    return ChoiceResult(
        choice,
        (float(m[0, 2]), float(m[1, 2]), float(m[2, 2])),
        tuple((float(r[0]), float(r[1]), float(r[2])) for r in m),
        (float(m[0, 3]), float(m[1, 3]), float(m[2, 3])),
    )


def choice_study(model: str | Path | None = None) -> list[ChoiceResult]:
    """Every combination of the modelling choices, best (closest to the paper) first."""
    names = [c.name for c in SCENARIO_FACTORS]
    combos = [
        dict(zip(names, values, strict=True))
        for values in itertools.product(*(c.values for c in SCENARIO_FACTORS))
    ]
    results = []
    for equations in EQUATIONS.values:
        maxima = table1_maxima(model, [Scenario(**c) for c in combos], equations)  # type: ignore[arg-type]
        for c, m in zip(combos, maxima, strict=True):
            results.append(_result({**c, "equations": equations}, m))
    return sorted(results, key=lambda r: r.worst_rel)


def scan(
    model: str | Path | None,
    base: Scenario,
    equations: Equations,
    field: str,
    values: NDArray[np.float64],
) -> list[ChoiceResult]:
    """The three maxima for each value of one scenario field, the rest as in ``base``."""
    bases = [replace(base, **{field: float(x)}) for x in values]  # type: ignore[arg-type]
    out = []
    for b, m in zip(bases, table1_maxima(model, bases, equations), strict=True):
        choice: dict[str, Any] = {c.name: getattr(b, c.name) for c in SCENARIO_FACTORS}
        choice |= {
            "equations": equations,
            "stiffness_nm_per_rad": b.stiffness_nm_per_rad,
            "damping_nms_per_rad": b.damping_nms_per_rad,
        }
        out.append(_result(choice, m))
    return out


def fit_drives(model: str | Path | None, choice: dict[str, Any]) -> ChoiceResult:
    """Stiffness and damping that bring the three maxima closest to the paper (a hypothesis).

    Nelder–Mead on (log k, log c) minimising the largest relative difference, with the scenario
    choices and equations of ``choice``.
    """
    from scipy.optimize import minimize

    base = Scenario(**{c.name: choice[c.name] for c in SCENARIO_FACTORS})
    equations: Equations = choice.get("equations", EQUATIONS.default)

    def run(x: np.ndarray) -> ChoiceResult:
        k, c = np.exp(x)
        return scan(
            model,
            replace(base, stiffness_nm_per_rad=float(k)),
            equations,
            "damping_nms_per_rad",
            np.array([c]),
        )[0]

    best = minimize(
        lambda x: run(x).worst_rel,
        np.log(FIT_START),
        method="Nelder-Mead",
        options={"xatol": 1e-3, "fatol": 1e-4, "maxiter": 120},
    )
    return run(best.x)


@dataclass(frozen=True)
class ChoiceEffect:
    """What switching one modelling choice away from its default does to every variant's maxima."""

    choice: str
    """The choice's name (a field of :data:`agrosim.choices.MODELLING_CHOICES`)."""
    value: str
    """The value switched to (the default is the choice's default)."""
    change_m: tuple[tuple[float, float, float, float], ...]
    """Per variant I, II, III: the change (switched − default) of max |Δp_x|, |Δp_y|, |Δp_z| and
    max ‖Δp‖ over the motion [m], every other choice at its default."""
    largest_any_m: float
    """The largest |change| of any of those twelve maxima over every combination of the other
    choices (the factorial's pairs that differ in this choice only) [m]."""

    @property
    def largest_m(self) -> float:
        """The largest |change| of the twelve maxima from the defaults [m]."""
        return max(abs(x) for row in self.change_m for x in row)

    @property
    def largest_at(self) -> tuple[str, str]:
        """(variant, quantity) of :attr:`largest_m`; quantity ``x``, ``y``, ``z`` or ``norm``."""
        flat = [
            (abs(x), v, q)
            for v, row in zip(TABLE1_VARIANTS, self.change_m, strict=True)
            for q, x in zip(QUANTITIES, row, strict=True)
        ]
        _, v, q = max(flat)
        return v, q


QUANTITIES = ("x", "y", "z", "norm")
"""The maxima each variant is judged by: max |Δp| per axis and max ‖Δp‖."""


def maxima_of(r: ChoiceResult) -> NDArray[np.float64]:
    """(3 variants, 4): max |Δp_x|, |Δp_y|, |Δp_z| and max ‖Δp‖ over the motion [m]."""
    return np.column_stack([np.array(r.max_abs_m), np.array(r.max_norm_m)])


def defaults_result(results: list[ChoiceResult]) -> ChoiceResult:
    """The factorial's row with every modelling choice at its default."""
    want = {c.name: c.default for c in MODELLING_CHOICES}
    return next(r for r in results if all(r.choice[k] == v for k, v in want.items()))


def choice_effects(results: list[ChoiceResult]) -> list[ChoiceEffect]:
    """Each open choice's effect on each variant's per-axis maxima and max ‖Δp‖ (the factorial).

    One effect per non-default value of each choice in :data:`agrosim.choices.MODELLING_CHOICES`:
    from the defaults, and the largest over every combination of the other choices.
    """
    names = [c.name for c in MODELLING_CHOICES]
    by_key = {tuple(r.choice[n] for n in names): r for r in results}
    base = maxima_of(defaults_result(results))
    out = []
    for i, choice in enumerate(MODELLING_CHOICES):
        for value in choice.values:
            if value == choice.default:
                continue
            largest = 0.0
            for key, r in by_key.items():
                if key[i] != choice.default:
                    continue
                other = by_key[(*key[:i], value, *key[i + 1 :])]
                largest = max(largest, float(np.abs(maxima_of(other) - maxima_of(r)).max()))
            switched = {
                **{c.name: c.default for c in MODELLING_CHOICES},
                choice.name: value,
            }
            alt = maxima_of(by_key[tuple(switched[n] for n in names)]) - base
            out.append(
                ChoiceEffect(
                    choice.name,
                    value,
                    tuple(tuple(float(x) for x in row) for row in alt),  # type: ignore[misc]
                    largest,
                )
            )
    return out

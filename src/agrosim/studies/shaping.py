"""Input shaping on variant III: theory against measurement, robustness, and the combination.

Every run is variant III on the batched analytic engine (``analytic-rk4``, one case at a time so
that its time series is kept; verified against MuJoCo in tests/test_shaping.py). The *residual
vibration after braking* of a run is its ring after its own motion ends — the tail of Δp(t),
command held — projected on the three poles of the unshaped ring (fitted once,
:func:`agrosim.studies.ringing.fit_ring`; :func:`~agrosim.studies.ringing.project_ring`): each
mode's amplitude at the end of the run's motion over the unshaped run's. That is what Singer &
Seering's V predicts for a linear plant (:func:`agrosim.control.shaping.residual_vibration`,
evaluated at the plant's linearised end-pose modes), so the two stand side by side. A model-free
figure goes with it: the largest distance ‖Δp − c0‖ from the rest offset c0 over the tail.

* :func:`shaping_study` — the unshaped run and each shaper (``zv``, ``zvd``, ``ei``, ``zv2``,
  ``zvd2``) designed on the end pose; the same shapers designed at ``mid-braking`` and
  ``start`` (the schedule); the robustness curves, each shaper and the feedforward with the
  controller's frequency off by δ (:data:`agrosim.choices.SHAPING_ERRORS`); and the combination,
  the feedforward with the controller's drive stiffness 10 % low, with and without shaping.
* The controller's frequency error δ is realised for every remedy the same way, as the
  controller's drive stiffness (1 + δ)² k (the frequency scales as √k): a shaper is then designed
  for ≈ f (1 + δ) (``design_error`` gives the exact figure), the feedforward inverts a drive
  (1 + δ)² too stiff.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from agrosim.choices import (
    COMPENSATION,
    EI_VTOL,
    SETTLE_BAND_M,
    SHAPER_POSE,
    SHAPING_COMBINATION_ERROR,
    SHAPING_ERRORS,
    compensation_label,
    shaper_kinds,
)
from agrosim.control.schedule import controller_arm, schedule_modes
from agrosim.control.shaping import (
    DESIGNS,
    Shaper,
    design_shaper,
    insensitivity_band,
    residual_vibration,
    single_mode_shaper,
)
from agrosim.engines import get
from agrosim.engines.base import SimulationResult
from agrosim.physics.kinematics import inverse
from agrosim.physics.modes import Mode, paper_drive_modes
from agrosim.plan import Plan, build_plan
from agrosim.scenario import Scenario, variant
from agrosim.studies.damped_sines import DampedSineFit
from agrosim.studies.modal_map import PathModes, modes_along
from agrosim.studies.ringing import fit_ring, project_ring

ENGINE = "analytic-rk4"
"""The engine of every run of the study."""
VARIANT = "III"
"""The Table 1 variant shaped (the fastest: the largest ring)."""
FEEDFORWARD = "feedforward"
"""The model-based remedy the shapers are compared with and combined with."""
THEORY_POINTS = 31
"""Controller frequency errors on which the theory curves are evaluated, evenly over the
robustness runs' range."""


@dataclass(frozen=True)
class ShapedRun:
    """One run's motion error and its ring after the motion, against the unshaped run's."""

    label: str
    """Compensation and shaper, e.g. ``shaped:zvd`` or ``feedforward+shaped:ei``."""
    delay_s: float
    """Time the shaper adds to the motion [s] (0 without one)."""
    design_error: float
    """The shaper's design frequency over the true lowest mode's, minus 1 [1] (NaN without)."""
    theory: tuple[float, ...]
    """Singer & Seering's V at each true end-pose mode [1] (NaN without a shaper)."""
    measured: tuple[float, ...]
    """Each mode's ring amplitude at the end of the motion over the unshaped run's [1]."""
    ring_m: float
    """max ‖Δp − c0‖ over the tail [m]."""
    ring_ratio: float
    """:attr:`ring_m` over the unshaped run's [1]."""
    max_motion_m: float
    """max ‖Δp‖ during the motion (against the shaped command) [m]."""
    settled_s: float
    """Last time ‖Δp − c0‖ exceeds :data:`agrosim.choices.SETTLE_BAND_M` [s] (from t = 0)."""


@dataclass(frozen=True)
class ShapingStudy:
    """Everything :func:`shaping_study` measured."""

    modes: tuple[Mode, ...]
    """The plant's linearised modes at the end pose."""
    ring: DampedSineFit
    """The free fit of the unshaped run's ring (its poles are the measurement's)."""
    nominal: list[ShapedRun]
    """The unshaped run, then each shaper designed on the end pose."""
    schedule: dict[str, list[ShapedRun]]
    """Pose (``mid-braking``, ``start``) → each shaper designed there."""
    errors: tuple[float, ...]
    """The controller's frequency errors δ of the robustness runs [1]."""
    robustness: dict[str, list[ShapedRun]]
    """Shaper name or ``feedforward`` → one run per δ."""
    theory_errors: np.ndarray
    """The controller frequency errors δ of the theory curves (:data:`THEORY_POINTS`) [1]."""
    theory: dict[str, np.ndarray]
    """Shaper name → V at each true end-pose mode for each δ of :attr:`theory_errors`,
    (n, modes) [1]: the shaper designed on the controller's model with stiffness (1 + δ)² k."""
    combination: list[ShapedRun]
    """The feedforward with the controller's stiffness off, without and with each shaper."""
    combination_error: float
    """That stiffness error: k_controller / k − 1 [1]."""
    path: PathModes | None = None
    """The plant's frozen-pose modes along the unshaped path."""
    bands: dict[str, tuple[float, float, float, float]] = field(default_factory=dict)
    """Single-mode shaper → its V ≤ V_tol band of the mode's frequency error ε (literature
    convention, :func:`~agrosim.control.shaping.insensitivity_band`): (ε_lo, ε_hi) undamped,
    then (ε_lo, ε_hi) at the lowest mode's ζ [1]."""
    elapsed_s: float = field(default=0.0)
    """Wall time of the study [s]."""
    runs: int = 0
    """Simulations run."""
    variant: str = VARIANT
    """The Table 1 variant shaped."""
    v_tol: float = EI_VTOL
    """The residual vibration a shaper's insensitivity is measured against [1]."""

    def summary(self) -> dict[str, object]:
        """JSON-ready numbers."""

        def rows(runs: list[ShapedRun]) -> list[dict[str, object]]:
            return [
                {
                    "label": r.label,
                    "delay_s": r.delay_s,
                    "design_error": _json(r.design_error),
                    "theory": [_json(x) for x in r.theory],
                    "measured": list(r.measured),
                    "ring_m": r.ring_m,
                    "ring_ratio": r.ring_ratio,
                    "max_motion_m": r.max_motion_m,
                    "settled_s": r.settled_s,
                }
                for r in runs
            ]

        return {
            "variant": VARIANT,
            "engine": ENGINE,
            "end_pose_modes": [
                {"f_n_hz": m.f_n_hz, "f_d_hz": m.f_d_hz, "zeta": m.zeta} for m in self.modes
            ],
            "nominal": rows(self.nominal),
            "schedule": {pose: rows(r) for pose, r in self.schedule.items()},
            "controller_frequency_errors": list(self.errors),
            "robustness": {name: rows(r) for name, r in self.robustness.items()},
            "theory_controller_frequency_errors": self.theory_errors.tolist(),
            "theory": {name: v.tolist() for name, v in self.theory.items()},
            "combination_stiffness_error": self.combination_error,
            "combination": rows(self.combination),
            "insensitivity_bands": {k: list(v) for k, v in self.bands.items()},
            "elapsed_s": self.elapsed_s,
            "runs": self.runs,
        }


def _json(x: float) -> float | None:
    return None if math.isnan(x) else x


def end_pose_modes(scenario: Scenario, plan: Plan) -> tuple[Mode, ...]:
    """The plant's linearised modes at rest at the end of the scenario's path."""
    q_end = inverse(plan.arm, np.asarray(scenario.end_m), scenario.branch)
    return paper_drive_modes(plan.arm, q_end, plan.stiffness_nm_per_rad, plan.damping_nms_per_rad)


def _measure(
    plan: Plan,
    r: SimulationResult,
    modes: tuple[Mode, ...],
    poles: list[tuple[float, float]],
    reference: tuple[np.ndarray, float] | None,
) -> ShapedRun:
    amps, offset, ring = project_ring(r, poles)
    shaper: Shaper | None = plan.shaper
    if shaper is None:
        theory = tuple(float("nan") for _ in modes)
        design = float("nan")
    else:
        theory = tuple(float(residual_vibration(shaper, m.f_n_hz, m.zeta)) for m in modes)
        s = plan.scenario
        f = _design_frequency(
            plan, float(s.controller_stiffness_scale), float(s.controller_mass_scale)
        )
        design = f / modes[0].f_n_hz - 1
    ref_amps, ref_ring = reference if reference is not None else (amps, ring)
    dev = np.linalg.norm(r.error - offset, axis=1)
    out = np.flatnonzero(dev > SETTLE_BAND_M)
    return ShapedRun(
        plan.scenario.compensation_label,
        shaper.delay_s if shaper is not None else 0.0,
        design,
        theory,
        tuple(float(a / b) for a, b in zip(amps, ref_amps, strict=True)),
        ring,
        ring / ref_ring,
        r.max_norm_error_m(plan.duration_s),
        float(r.t[out[-1]]) if out.size else 0.0,
    )


def _design_frequency(plan: Plan, stiffness_scale: float, mass_scale: float) -> float:
    """The lowest natural frequency of the controller's model at the shaper's pose [Hz].

    Cached on the model errors and the pose (the robustness runs share them across shapers).
    """
    key = (plan.scenario.shaper_pose, stiffness_scale, mass_scale, plan.scenario.motion)
    if key not in _DESIGN_CACHE:
        modes = schedule_modes(
            plan.scenario.motion,
            controller_arm(plan.nominal, mass_scale),
            plan.stiffness_nm_per_rad * stiffness_scale,
            plan.damping_nms_per_rad,
            plan.scenario.shaper_pose,
        )
        _DESIGN_CACHE[key] = modes[0].f_n_hz
    return _DESIGN_CACHE[key]


_DESIGN_CACHE: dict[tuple[object, ...], float] = {}


def _theory(
    kinds: tuple[str, ...], plan: Plan, modes: tuple[Mode, ...], errors: np.ndarray
) -> dict[str, np.ndarray]:
    """V at each true mode of each shaper designed with the controller's stiffness (1 + δ)² k."""
    out = {k: np.empty((errors.size, len(modes))) for k in kinds}
    for i, d in enumerate(errors):
        design = schedule_modes(
            plan.reference,
            plan.nominal,
            plan.stiffness_nm_per_rad * (1 + d) ** 2,
            plan.damping_nms_per_rad,
        )
        for k in kinds:
            shaper = design_shaper(k, design)  # type: ignore[arg-type]
            out[k][i] = [float(residual_vibration(shaper, m.f_n_hz, m.zeta)) for m in modes]
    return out


def shaping_study(
    model: str | Path | None = None,
    errors: tuple[float, ...] = SHAPING_ERRORS,
    shapers: tuple[str, ...] | None = None,
) -> ShapingStudy:
    """Run the study of the module doc on the arm of ``model``.

    Args:
        model: MJCF model of the arm (default the shipped one).
        errors: The controller's frequency errors δ of the robustness curves [1].
        shapers: The shapers measured (default every one).
    """
    start = time.perf_counter()
    kinds = shaper_kinds() if shapers is None else tuple(shapers)
    engine = get(ENGINE)

    n_runs = [0]

    def run(s: Scenario) -> tuple[Plan, SimulationResult]:
        plan = build_plan(s, model)
        n_runs[0] += 1
        return plan, engine.simulate(plan)

    base = variant(VARIANT)
    plan0, r0 = run(base)
    modes = end_pose_modes(base, plan0)
    ring = fit_ring(r0, seed=[(m.f_d_hz, m.decay_per_s) for m in modes])
    poles = [(m.frequency_hz, m.decay_per_s) for m in ring.modes]
    amps0, _, ring0 = project_ring(r0, poles)
    ref = (amps0, ring0)

    def measured(s: Scenario) -> ShapedRun:
        plan, r = run(s)
        return _measure(plan, r, modes, poles, ref)

    nominal = [_measure(plan0, r0, modes, poles, ref)]
    nominal += [measured(variant(VARIANT, shaper=k)) for k in kinds]
    schedule = {
        pose: [measured(variant(VARIANT, shaper=k, shaper_pose=pose)) for k in kinds]
        for pose in SHAPER_POSE.values
        if pose != SHAPER_POSE.default
    }
    exact = {r.label: r for r in nominal}  # δ = 0 is the nominal run: not run twice
    robust: dict[str, list[ShapedRun]] = {}
    for name in (*kinds, FEEDFORWARD):
        fields = {"shaper": name} if name in kinds else {"compensation": name}
        robust[name] = [
            exact[compensation_label(COMPENSATION.default, name)]
            if d == 0 and name in kinds
            else measured(variant(VARIANT, controller_stiffness_scale=(1 + d) ** 2, **fields))
            for d in errors
        ]
    fine = np.linspace(min(errors), max(errors), THEORY_POINTS)
    theory = _theory(kinds, plan0, modes, fine)
    scale = 1 + SHAPING_COMBINATION_ERROR
    combination = [
        measured(variant(VARIANT, compensation=FEEDFORWARD, controller_stiffness_scale=scale))
    ]
    combination += [
        measured(
            variant(VARIANT, compensation=FEEDFORWARD, shaper=k, controller_stiffness_scale=scale)
        )
        for k in kinds
    ]
    path = modes_along(
        plan0.reference, plan0.arm, plan0.stiffness_nm_per_rad, plan0.damping_nms_per_rad, 13
    )
    bands = {}
    f1, z1 = modes[0].f_n_hz, modes[0].zeta
    for k in kinds:
        single, count = DESIGNS[k]
        if count == 1:
            bands[k] = (
                *insensitivity_band(single_mode_shaper(single, f1, 0.0), f1, 0.0),
                *insensitivity_band(single_mode_shaper(single, f1, z1), f1, z1),
            )
    return ShapingStudy(
        modes,
        ring,
        nominal,
        schedule,
        tuple(errors),
        robust,
        fine,
        theory,
        combination,
        SHAPING_COMBINATION_ERROR,
        path,
        bands,
        time.perf_counter() - start,
        n_runs[0],
    )

"""What step each engine needs: the measurements behind the step criteria in agrosim.choices.

Run: ``python validation/step_accuracy.py``.

1. Fixed steps. For stiff and strongly damped arms (variant III's path, 0.1 s tail), and for
   two-inertia drives with stiff motor loops (:data:`TWO_INERTIA`), each fixed-step method runs
   at h·|λ| ≈ 0.5 … 0.125 (|λ| the fastest linearised eigenvalue along the path, links and
   motors, :attr:`agrosim.plan.Plan.modes`), and its error time series is compared,
   pointwise, with the batched RK4 engine at h·|λ| ≈ 0.03 (8× below 0.25): the gap relative to
   max |Δp|. The criteria (``RK4_MAX_STEP_RATE``, ``MUJOCO_RK4_MAX_STEP_RATE``) are the largest
   h·|λ| whose worst gap is below 1e-3.
2. Adaptive steps. DOP853 at the engine's tolerances on variant III for k from 2.5e4 to 1e9
   N·m/rad (shorter tails for the stiffest): radians of the fastest mode per step, |λ| T / steps,
   steps counted as right-hand-side evaluations / 12 (DOP853's stages per step). The largest is
   ``ADAPTIVE_RADIANS_PER_STEP``: a run needs about |λ| T / that many steps, or more.
"""

from __future__ import annotations

import math
import time

import numpy as np

from agrosim import choices, engines
from agrosim.plan import build_plan
from agrosim.scenario import variant

CASES = [
    {"stiffness_nm_per_rad": 1e6},
    {"stiffness_nm_per_rad": 1e8},
    {"stiffness_nm_per_rad": 1e10},
    {"damping_nms_per_rad": 2e4},
    {"damping_nms_per_rad": 0.0},
    {"stiffness_nm_per_rad": 1e8, "damper": "relative"},
]
TWO_INERTIA = [(1.0, 1.0), (30.0, 0.1), (100.0, 1.0), (100.0, 0.1)]
"""Two-inertia plants measured too, (s, ζ) of the paper-limit schedule from the shipped preset
(:func:`agrosim.physics.two_inertia.paper_limit_drive`: K_p = s·K_p0, B = B0/s, the motor loop's
damping ratio ζ): the preset's loop, and stiff ones whose motor modes are the plant's fastest
(|λ| to 1.26e4 1/s), damped and nearly undamped."""
RATES = (0.5, 0.25, 0.2, 0.15, 0.125)
REFERENCE_RATE = 0.03125
GAP = 1e-3
"""The accuracy a criterion promises: pointwise gap below this fraction of max |Δp|."""
METHODS = {
    "analytic-rk4": ("analytic-rk4", {}),
    "MuJoCo RK4": ("mujoco", {}),
}
ADAPTIVE = [(2.5e4, 0.5), (1e5, 0.5), (1e6, 0.5), (1e7, 0.5), (1e8, 0.05), (1e9, 0.01)]
"""(k [N·m/rad], tail [s]) of the adaptive measurements."""
DOP853_STAGES = 12


METHOD_LABELS = {"analytic-rk4": "batched RK4 engine", "MuJoCo RK4": "MuJoCo RK4"}
"""The README's names of the methods."""


def readme_block(worst: dict[str, dict[float, float]]) -> str:
    """The README's table: the worst gap of each method at each h·|λ|."""
    lines = [
        "| method | " + " | ".join(f"h·\\|λ\\| ≤ {r:g}" for r in RATES) + " |",
        "|---" * (len(RATES) + 1) + "|",
    ]
    for method, label in METHOD_LABELS.items():
        lines.append(f"| {label} | " + " | ".join(f"{worst[method][r]:.2e}" for r in RATES) + " |")
    return "\n".join(lines)


def step_for(rate: float, lam: float) -> float:
    """The largest divisor of the sample period with h·|λ| ≤ rate."""
    period = choices.SAMPLE_PERIOD_S
    return period / max(1, math.ceil(period * lam / rate))


def two_inertia_cases() -> list[dict[str, object]]:
    """The scenario fields of :data:`TWO_INERTIA`'s plants."""
    from agrosim.physics.two_inertia import paper_limit_drive
    from agrosim.studies.drives import preset

    base = preset()
    arm = build_plan(variant("I")).nominal
    b0, kp0 = float(base.B[0]), float(base.kp[0])
    return [
        {"drive": paper_limit_drive(arm, "absolute", s, b0, kp0, zeta)} for s, zeta in TWO_INERTIA
    ]


def _label(kw: dict[str, object]) -> str:
    drive = kw.get("drive")
    if drive is not None:
        d = drive  # a TwoInertiaDrive
        kp, b, kd = d.kp[0], d.B[0], d.kd[0]  # type: ignore[attr-defined]
        return f"two-inertia, K_p {kp:.3g} N·m/rad, B {b:.3g} kg·m², K_d {kd:.3g} N·m·s/rad"
    return ", ".join(f"{k.split('_')[0]} {v}" for k, v in kw.items())


def fixed_steps() -> dict[str, dict[float, float]]:
    worst: dict[str, dict[float, float]] = {m: dict.fromkeys(RATES, 0.0) for m in METHODS}
    print("pointwise gap / max |Δp| against the RK4 engine at h·|λ| ≈ 0.03 (variant III)")
    for kw in [*CASES, *two_inertia_cases()]:
        plan = build_plan(variant("III", tail_s=0.1, **kw))
        lam = plan.modes.fastest_rate_per_s
        ref = engines.get(
            "analytic-rk4", timestep_s=step_for(REFERENCE_RATE, lam), check_step=False
        ).simulate(plan)
        scale = np.abs(ref.error).max()
        print(f"  {_label(kw)} (|λ| = {lam:.4g} 1/s, max |Δp| = {1e3 * scale:.4g} mm)")
        for method, (name, options) in METHODS.items():
            cells = []
            for rate in RATES:
                h = step_for(rate, lam)
                r = engines.get(name, timestep_s=h, check_step=False, **options).simulate(plan)
                gap = float(np.abs(r.error - ref.error).max() / scale)
                worst[method][rate] = max(worst[method][rate], gap)
                cells.append(f"h·|λ| = {h * lam:.3f}: {gap:.2e}")
            print(f"    {method:13s} " + "   ".join(cells))
    print("worst gap over the cases:")
    for method, gaps in worst.items():
        print(f"  {method:13s} " + "   ".join(f"h·|λ| ≤ {r:g}: {g:.2e}" for r, g in gaps.items()))
    for method, rate in (
        ("analytic-rk4", choices.RK4_MAX_STEP_RATE),
        ("MuJoCo RK4", choices.MUJOCO_RK4_MAX_STEP_RATE),
    ):
        print(
            f"criterion of {method}: h·|λ| ≤ {rate:g} (worst {worst[method][rate]:.1e}); the "
            f"largest measured with a worst gap below {GAP:g}: {largest_meeting(worst[method]):g}"
        )
    return worst


def largest_meeting(gaps: dict[float, float], gap: float | None = None) -> float:
    """The largest measured h·|λ| whose worst gap is below ``gap`` (default :data:`GAP`)."""
    return max(r for r, g in gaps.items() if g < (GAP if gap is None else gap))


def own_choice() -> None:
    print("each engine's own step against its default forced, variant III (same reference):")
    for k in (1e8, 1e10):
        plan = build_plan(variant("III", tail_s=0.1, stiffness_nm_per_rad=k))
        lam = plan.modes.fastest_rate_per_s
        ref = engines.get(
            "analytic-rk4", timestep_s=step_for(REFERENCE_RATE, lam), check_step=False
        ).simulate(plan)
        scale = np.abs(ref.error).max()
        for name in ("mujoco", "analytic-rk4"):
            e = engines.get(name)
            step = e.step_for(plan)  # type: ignore[attr-defined]
            cells = []
            for label, h in (("default", step.default_s), ("chosen", step.timestep_s)):
                try:
                    r = engines.get(name, timestep_s=h, check_step=False).simulate(plan)
                    gap = f"{float(np.abs(r.error - ref.error).max() / scale):.2e}"
                except Exception as exc:  # the default step may diverge
                    gap = f"diverged ({type(exc).__name__})"
                cells.append(f"{label} {h * 1e3:.4g} ms: {gap}")
            print(f"  k = {k:.0e} N·m/rad, {name:12s} " + "   ".join(cells))


def adaptive_steps() -> float:
    print("DOP853 (rtol 1e-10): radians of the fastest mode per step, variant III")
    largest = 0.0
    for k, tail in ADAPTIVE:
        plan = build_plan(variant("III", stiffness_nm_per_rad=k, tail_s=tail))
        lam = plan.modes.fastest_rate_per_s
        t = time.perf_counter()
        with_limit = engines.get("analytic")
        from agrosim.scenario.budget import limits

        with limits(adaptive_steps=10**9):
            r = with_limit.simulate(plan)
        steps = r.settings["rhs_evaluations"] / DOP853_STAGES
        per_step = lam * plan.end_time_s / steps
        largest = max(largest, per_step)
        print(
            f"  k = {k:.1e} N·m/rad: |λ| = {lam:.4g} 1/s over {plan.end_time_s:.3f} s, "
            f"{steps:,.0f} steps, {per_step:.2f} rad per step ({time.perf_counter() - t:.1f} s)"
        )
    print(
        f"largest: {largest:.2f} rad per step (ADAPTIVE_RADIANS_PER_STEP = "
        f"{choices.ADAPTIVE_RADIANS_PER_STEP:g})"
    )
    return largest


if __name__ == "__main__":
    worst = fixed_steps()
    own_choice()
    adaptive_steps()
    print("README block:")
    print(readme_block(worst))

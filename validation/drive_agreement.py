"""How the engines agree on a two-inertia drive: the figures quoted in the README and the tests.

Run: ``python validation/drive_agreement.py``. For the shipped preset on the three Table 1
variants, and on variant III with a torque limit that clips, it prints each engine's max |Δp|
over the motion and the largest pointwise gap max_t |Δp_engine(t) − Δp_adaptive(t)| against the
adaptive engine (DOP853 with the clip's switches located as events, rtol 1e-12), the switches,
and each engine's wall time; then the step convergence of the batched engine's switch-aware RK4.
"""

from __future__ import annotations

import time

import numpy as np

from agrosim import engines
from agrosim.plan import build_plan
from agrosim.scenario import variant
from agrosim.studies.drives import SATURATING_TORQUE_LIMIT_NM, preset


def main() -> None:
    drive = preset()
    clipping = drive.with_values(torque_limit_nm=SATURATING_TORQUE_LIMIT_NM)
    cases = [(v, "preset", drive) for v in ("I", "II", "III")] + [("III", "clipping", clipping)]
    reference = engines.get("analytic", rtol=1e-12, atol=1e-14)
    print(
        f"{'variant':8s}{'limit':10s}{'switches':>9s}{'engine':>14s}{'max |Δp| [mm]':>15s}"
        f"{'pointwise gap [µm]':>20s}{'time [s]':>10s}"
    )
    for name, label, d in cases:
        plan = build_plan(variant(name, drive=d))
        t0 = time.perf_counter()
        ref = reference.simulate(plan)
        ref_wall = time.perf_counter() - t0
        for e in engines.names():
            t0 = time.perf_counter()
            r = ref if e == "analytic" else engines.get(e).simulate(plan)
            wall = ref_wall if e == "analytic" else time.perf_counter() - t0
            gap = np.abs(r.error - ref.error).max()
            print(
                f"{name:8s}{label:10s}{ref.settings['switches']:9d}{e:>14s}"
                f"{1e3 * r.max_abs_error_m().max():15.6f}{1e6 * gap:20.5f}{wall:10.2f}"
            )
    plan = build_plan(variant("III", drive=clipping))
    ref = reference.simulate(plan)
    steps = (1e-3, 5e-4, 2.5e-4, 1.25e-4)
    gaps = [
        np.abs(engines.get("analytic-rk4", timestep_s=h).simulate(plan).error - ref.error).max()
        for h in steps
    ]
    order = np.polyfit(np.log(steps), np.log(gaps), 1)[0]
    print("\nswitch-aware RK4 on variant III with the clipping limit, pointwise gap [µm]:")
    print(
        "  " + ", ".join(f"{1e3 * h:g} ms: {1e6 * g:.3g}" for h, g in zip(steps, gaps, strict=True))
    )
    print(f"  fitted order {order:.2f}")


if __name__ == "__main__":
    main()

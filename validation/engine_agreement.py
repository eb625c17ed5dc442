"""How closely MuJoCo matches the analytic engine, per integrator and step.

Run: ``python validation/engine_agreement.py``. Prints, for each MuJoCo integrator and step, the
largest pointwise gap max_t |Δp_MuJoCo(t) − Δp_analytic(t)| over the three Table 1 variants and
both damper readings, in µm, and the MuJoCo wall time for all six runs; then the README's table
and sentence (between ``<!-- agreement:start -->`` and ``<!-- agreement:end -->``), rendered
from those gaps by :func:`readme_block`.
"""

from __future__ import annotations

import itertools
import time

import numpy as np

from agrosim import engines
from agrosim.choices import DAMPER, ENGINE_AGREEMENT_M, MUJOCO_TIMESTEP_S, TABLE1_VARIANTS
from agrosim.plan import build_plan
from agrosim.scenario import variant

INTEGRATORS = ("RK4", "implicitfast", "Euler")
FIRST_ORDER = ("implicitfast", "Euler")
"""The integrators whose gap halves with the step (the others are fourth order)."""
STEPS_S = (1e-3, 5e-4, 2.5e-4, 1.25e-4)


def _um(gap_m: float) -> str:
    g = 1e6 * gap_m
    if g >= 100:
        return f"{g:.0f} µm"
    if g >= 0.1:
        return f"{g:.2f} µm"
    return f"{g:.2g} µm"


def readme_block(gaps: dict[tuple[str, float], float]) -> str:
    """The README's table of gaps [m] by (integrator, step [s]), and what it implies."""
    steps = [
        ("step " if i == 0 else "")
        + f"{dt * 1e3:g} ms"
        + (" (default)" if dt == MUJOCO_TIMESTEP_S else "")
        for i, dt in enumerate(STEPS_S)
    ]
    lines = [
        "| MuJoCo integrator | " + " | ".join(steps) + " |",
        "|---|" + "---|" * len(STEPS_S),
    ]
    for integrator in INTEGRATORS:
        cells = [_um(gaps[(integrator, dt)]) for dt in STEPS_S]
        lines.append(f"| {integrator} | " + " | ".join(cells) + " |")
    fine = STEPS_S[-1]
    halving = np.mean(
        [gaps[(i, a)] / gaps[(i, b)] for i in FIRST_ORDER for a, b in itertools.pairwise(STEPS_S)]
    )
    needed = min(fine * ENGINE_AGREEMENT_M / gaps[(i, fine)] for i in FIRST_ORDER)
    lines += [
        "",
        f"The tests assert {ENGINE_AGREEMENT_M * 1e6:g} µm. The first-order integrators, whose gap "
        f"halves with the step (mean ratio per halving {halving:.2f}), would need a step of about "
        f"{needed * 1e6:.2g} µs to meet it.",
    ]
    return "\n".join(lines)


def measure(report: bool = False) -> dict[tuple[str, float], float]:
    """The largest gap [m] by (integrator, step [s]); ``report`` prints each as it is measured."""
    cases = [build_plan(variant(v, damper=d)) for v in TABLE1_VARIANTS for d in DAMPER.values]
    reference = [engines.get("analytic").simulate(p) for p in cases]
    if report:
        print(
            f"{'integrator':14s}{'step [ms]':>10s}{'max gap [µm]':>14s}{'worst case':>18s}"
            f"{'time [s]':>10s}"
        )
    found: dict[tuple[str, float], float] = {}
    for integrator in INTEGRATORS:
        for dt in STEPS_S:
            t0 = time.perf_counter()
            mj = engines.get("mujoco", timestep_s=dt, integrator=integrator)
            runs = [mj.simulate(p) for p in cases]
            wall = time.perf_counter() - t0
            gaps = [np.abs(r.error - a.error).max() for r, a in zip(runs, reference, strict=True)]
            worst = int(np.argmax(gaps))
            found[(integrator, dt)] = float(gaps[worst])
            label = f"{cases[worst].scenario.name}/{cases[worst].scenario.damper}"
            if report:
                print(
                    f"{integrator:14s}{dt * 1e3:10.3g}{1e6 * gaps[worst]:14.4f}{label:>18s}"
                    f"{wall:10.2f}"
                )
    return found


def main() -> None:
    found = measure(report=True)
    print("\nREADME block:\n")
    print(readme_block(found))


if __name__ == "__main__":
    main()

"""How closely MuJoCo matches the analytic engine, per integrator and step.

Run: ``python validation/engine_agreement.py``. Prints, for each MuJoCo integrator and step, the
largest pointwise gap max_t |Δp_MuJoCo(t) − Δp_analytic(t)| over the three Table 1 variants and
both damper readings, in µm, and the MuJoCo wall time for all six runs.
"""

from __future__ import annotations

import time

import numpy as np

from agrosim.engines import simulate_analytic, simulate_mujoco
from agrosim.scenario import TABLE1_VARIANTS, variant

INTEGRATORS = ("RK4", "implicitfast", "Euler")
STEPS_S = (1e-3, 5e-4, 2.5e-4, 1.25e-4)


def main() -> None:
    cases = [variant(v, damping=d) for v in TABLE1_VARIANTS for d in ("relative", "absolute")]
    reference = [simulate_analytic(s) for s in cases]
    print(
        f"{'integrator':14s}{'step [ms]':>10s}{'max gap [µm]':>14s}{'worst case':>18s}"
        f"{'time [s]':>10s}"
    )
    for integrator in INTEGRATORS:
        for dt in STEPS_S:
            t0 = time.perf_counter()
            runs = [simulate_mujoco(s, timestep_s=dt, integrator=integrator) for s in cases]
            wall = time.perf_counter() - t0
            gaps = [np.abs(r.error - a.error).max() for r, a in zip(runs, reference, strict=True)]
            worst = int(np.argmax(gaps))
            label = f"{cases[worst].name}/{cases[worst].damping}"
            print(
                f"{integrator:14s}{dt * 1e3:10.3g}{1e6 * gaps[worst]:14.4f}{label:>18s}{wall:10.2f}"
            )


if __name__ == "__main__":
    main()

"""Adaptive engine benchmark: the compiled DOP853 against scipy's, on the paper's runs.

Run: ``python benchmarks/adaptive_solver.py``.

For each damper reading, equation set and Table 1 variant: the wall time of one run of the
adaptive analytic engine with ``solver="compiled"`` (numba) and ``solver="scipy"``
(``solve_ivp``), measured in the same run (these machines are shared and noisy), their ratio,
and the largest pointwise distance between the two runs' P [m] against the run's largest
deflection ``max |Δp|`` [m]. The compiled kernels are compiled (or loaded from numba's cache)
before timing.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from agrosim import engines, variant
from agrosim.choices import DAMPER, EQUATIONS, TABLE1_VARIANTS


def timed(f: Callable[[], Any]) -> tuple[float, Any]:
    t = time.perf_counter()
    out = f()
    return time.perf_counter() - t, out


def main() -> None:
    engines.get("analytic").simulate(variant("III"))  # compile or load the kernels
    print(
        f"{'damper':9s} {'equations':9s} {'variant':7s} {'compiled [s]':>12s} {'scipy [s]':>10s}"
        f" {'ratio':>7s} {'max gap [m]':>12s} {'max |Δp| [m]':>13s}"
    )
    ratios, gaps = [], []
    for damper in DAMPER.values:
        for equations in EQUATIONS.values:
            for name in TABLE1_VARIANTS:
                s = variant(name, damper=damper)
                tc, c = timed(
                    lambda s=s, e=equations: engines.get("analytic", equations=e).simulate(s)
                )
                ts, r = timed(
                    lambda s=s, e=equations: engines.get(
                        "analytic", equations=e, solver="scipy"
                    ).simulate(s)
                )
                gap = float(np.abs(c.p - r.p).max())
                ratios.append(ts / tc)
                gaps.append(gap)
                print(
                    f"{damper:9s} {equations:9s} {name:7s} {tc:12.4f} {ts:10.3f} {ts / tc:6.0f}× "
                    f"{gap:12.2e} {np.abs(r.error).max():13.3e}"
                )
    print(
        f"compiled / scipy: {min(ratios):.0f}× to {max(ratios):.0f}× faster; largest gap "
        f"{max(gaps):.2e} m"
    )


if __name__ == "__main__":
    main()

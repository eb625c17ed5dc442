"""Roofline of the batched RK4 engine: how far its steps per second are from this machine's bound.

Run: ``python benchmarks/roofline.py [--cases N]``.

The work of one RK4 step of the arm is counted, not estimated: the kernel's own right-hand side
(``agrosim.engines.kernel._accel`` with the derived equations, as the engine runs it, with the
functions it inlines) is executed once in pure Python on numbers that count every addition,
multiplication, division and ``math.sin``/``math.cos`` call; a step is four such evaluations
plus the stage and update arithmetic, counted from the kernel's loop (six states: three stage
predictions of one multiply-add each, and the weighted sum ``dt/6 (k1 + 2 k2 + 2 k3 + k4)`` of
seven operations per state), 78 operations in all.

This machine's rates are measured with kernels compiled by the same numba in the same run:

- arithmetic: a loop of eight independent multiply-add chains per core (scalar code, as the
  engine's per-case loop is), and the same over arrays where LLVM vectorises (the SIMD peak a
  layout with cases in SIMD lanes could reach);
- ``sin`` and ``cos``: libm's, called on varying arguments as the engine calls them.

The bound is per core ``1 / (4 (n_arith / arith_rate + n_trig · t_trig) + 78 / arith_rate)``
steps per second, times the cores the engine uses; the engine's rate is measured on the sweep
benchmark's grid (``benchmarks/sweep_benchmark.py``: variant III, 16 speeds × stiffnesses, at
0.25 ms).
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import time
from pathlib import Path
from typing import Any, ClassVar

import numba
import numpy as np

from agrosim import engines
from agrosim.engines import kernel

UPDATE_OPS = 78
"""Arithmetic of one RK4 step besides its four right-hand sides (see the module docstring)."""


class Counted(float):
    """A float that counts the arithmetic done on it (in :attr:`ops`)."""

    ops: ClassVar[dict[str, int]] = {"arith": 0, "trig": 0}

    def _op(self, other: Any, f: Any) -> Counted:
        Counted.ops["arith"] += 1
        return Counted(f(float(self), float(other)))

    def __add__(self, o: Any) -> Counted:
        return self._op(o, float.__add__)

    def __radd__(self, o: Any) -> Counted:
        return self._op(o, float.__radd__)

    def __sub__(self, o: Any) -> Counted:
        return self._op(o, float.__sub__)

    def __rsub__(self, o: Any) -> Counted:
        return self._op(o, float.__rsub__)

    def __mul__(self, o: Any) -> Counted:
        return self._op(o, float.__mul__)

    def __rmul__(self, o: Any) -> Counted:
        return self._op(o, float.__rmul__)

    def __truediv__(self, o: Any) -> Counted:
        return self._op(o, float.__truediv__)

    def __rtruediv__(self, o: Any) -> Counted:
        return self._op(o, float.__rtruediv__)

    def __neg__(self) -> Counted:
        Counted.ops["arith"] += 1
        return Counted(-float(self))


class CountingMath:
    """``math`` with ``sin`` and ``cos`` counted."""

    @staticmethod
    def sin(x: float) -> Counted:
        Counted.ops["trig"] += 1
        return Counted(math.sin(x))

    @staticmethod
    def cos(x: float) -> Counted:
        Counted.ops["trig"] += 1
        return Counted(math.cos(x))

    def __getattr__(self, name: str) -> Any:
        return getattr(math, name)


def count_rhs() -> dict[str, int]:
    """Operations of one right-hand side of the batched engine (derived equations)."""
    rng = np.random.default_rng(0)
    p = [Counted(x) for x in rng.uniform(0.1, 1.0, kernel.N_PARAMS)]
    q, w, qc, wc = ([Counted(x) for x in rng.uniform(-1, 1, 3)] for _ in range(4))
    out = [0.0, 0.0, 0.0]
    saved = {n: getattr(kernel, n) for n in ("math", "terms_scalar", "terms_derived")}
    kernel.math = CountingMath()  # type: ignore[assignment]
    kernel.terms_scalar = kernel.terms_scalar.py_func  # type: ignore[assignment]
    kernel.terms_derived = kernel.terms_derived.py_func  # type: ignore[assignment]
    Counted.ops = {"arith": 0, "trig": 0}
    try:
        kernel._accel.py_func(p, q, w, qc, wc, False, out)
    finally:
        for n, v in saved.items():
            setattr(kernel, n, v)
    return dict(Counted.ops)


@numba.njit(cache=True)
def _fma_chains(n: int, x: float) -> float:
    a0, a1, a2, a3, a4, a5, a6, a7 = 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8
    for _ in range(n):
        a0 = a0 * x + 1e-9
        a1 = a1 * x + 1e-9
        a2 = a2 * x + 1e-9
        a3 = a3 * x + 1e-9
        a4 = a4 * x + 1e-9
        a5 = a5 * x + 1e-9
        a6 = a6 * x + 1e-9
        a7 = a7 * x + 1e-9
    return a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7


@numba.njit(cache=True, fastmath=True)
def _fma_simd(n: int, v: np.ndarray, x: float) -> float:
    for _ in range(n):
        for i in range(v.shape[0]):
            v[i] = v[i] * x + 1e-9
    return v.sum()


@numba.njit(cache=True)
def _trig(v: np.ndarray) -> float:
    s = 0.0
    for i in range(v.shape[0]):
        s += math.sin(v[i]) + math.cos(v[i] * 1.0000001)
    return s


def best_of(f: Any, repeat: int = 5) -> float:
    f()  # compile, warm up
    best = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return best


def machine_rates() -> dict[str, float]:
    """Per-core rates of this machine: scalar and SIMD arithmetic [op/s], sin or cos [s each]."""
    n = 20_000_000
    t_fma = best_of(lambda: _fma_chains(n, 0.999999))
    v = np.full(256, 0.5)  # in L1
    m = 200_000
    t_simd = best_of(lambda: _fma_simd(m, v, 0.999999))
    args = np.random.default_rng(1).uniform(-3.0, 3.0, 2_000_000)
    t_trig = best_of(lambda: _trig(args))
    return {
        "scalar_ops_per_s": 2 * 8 * n / t_fma,
        "simd_ops_per_s": 2 * v.size * m / t_simd,
        "trig_s": t_trig / (2 * args.size),
    }


def engine_rate(n_cases: int) -> tuple[float, int]:
    """Trajectory-steps/s of the batched engine on the sweep benchmark's grid, and its threads."""
    path = Path(__file__).with_name("sweep_benchmark.py")
    spec = importlib.util.spec_from_file_location("sweep_benchmark", path)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    sc = bench.cases(n_cases)
    rk4 = engines.get("analytic-rk4", timestep_s=bench.DT)
    rk4.simulate_batch(sc[:2])
    t, _ = bench.timed(lambda: rk4.simulate_batch(sc))
    return bench.steps_of(sc) / t, numba.get_num_threads()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=64, help="cases of the sweep grid (default 64)")
    a = ap.parse_args()
    ops = count_rhs()
    rates = machine_rates()
    rate, threads = engine_rate(a.cases)
    arith = 4 * ops["arith"] + UPDATE_OPS
    trig = 4 * ops["trig"]
    t_scalar = arith / rates["scalar_ops_per_s"] + trig * rates["trig_s"]
    t_simd = arith / rates["simd_ops_per_s"] + trig * rates["trig_s"]
    cores = min(threads, os.cpu_count() or 1)
    bound, bound_simd = cores / t_scalar, cores / t_simd
    print(f"one RK4 step of the arm: {arith} arithmetic operations, {trig} sin/cos (counted)")
    print(
        f"this machine, per core: {rates['scalar_ops_per_s']:.3e} scalar op/s, "
        f"{rates['simd_ops_per_s']:.3e} SIMD op/s, sin or cos {1e9 * rates['trig_s']:.1f} ns"
    )
    share = trig * rates["trig_s"] / t_scalar
    print(
        f"bound on {cores} cores: {bound:.3e} steps/s (scalar; sin/cos {100 * share:.0f} % of it), "
        f"{bound_simd:.3e} steps/s (SIMD arithmetic)"
    )
    print(
        f"batched engine: {rate:.3e} trajectory-steps/s with {threads} threads = "
        f"{rate / bound:.2f} of the scalar bound"
    )


if __name__ == "__main__":
    main()

"""Compiled kernel of the adaptive analytic engine: Dormand and Prince's DOP853, in scalars.

The method is the explicit Runge–Kutta pair of order 8 with error estimators of orders 5 and 3
(Hairer, Nørsett and Wanner, *Solving Ordinary Differential Equations I*, 2nd ed., Sec. II.10),
with scipy's tableau (``scipy.integrate._ivp.dop853_coefficients``, passed in as arrays) and
scipy's step-size control, written out step for step: the error norm of
``scipy.integrate.DOP853._estimate_error_norm``, the factor ``0.9 · err^(−1/8)`` limited to
[0.2, 10] (no growth right after a rejection), the initial step of
``scipy.integrate._ivp.common.select_initial_step`` and the minimum step of ten units in the
last place of t. What differs: the output times are step ends (a step is shortened to land on
the next one) instead of DOP853's dense-output polynomial, so no interpolation error enters the
samples. ``tests/test_engines.py`` holds the two integrations to each other.

The right-hand side is the one of the batched engine (``agrosim.engines.kernel._accel``: the
derived equations, or eqs (1)–(3) as printed, and the Kelvin–Voigt drives); the drive command
inside a piece is its piecewise polynomial (the arrays of a ``scipy.interpolate.PPoly``),
evaluated by Horner's rule.
"""

from __future__ import annotations

import functools
import importlib.util
import math
from pathlib import Path
from types import ModuleType

import numba
import numpy as np

from agrosim.engines.kernel import _accel as accel

SAFETY = 0.9
"""Factor on the step the error's asymptotics suggest (scipy's)."""
MIN_FACTOR = 0.2
"""Smallest factor by which one step may shrink the next (scipy's)."""
MAX_FACTOR = 10.0
"""Largest factor by which one step may grow the next (scipy's)."""
ERROR_EXPONENT = -1.0 / 8.0
"""−1 / (order of the error estimator + 1)."""

OK, TOO_SMALL_STEP, NOT_FINITE = 0, 1, 2
"""The kernel's status codes."""


@functools.cache
def scipy_tableau() -> ModuleType:
    """The DOP853 tableau of scipy (``scipy.integrate._ivp.dop853_coefficients``), one source.

    Read from its file, which needs numpy alone, so that the compiled engine does not pay for
    importing ``scipy.integrate`` (half a second); the package's own import if the file moved.
    """
    import scipy

    path = Path(scipy.__file__).parent / "integrate" / "_ivp" / "dop853_coefficients.py"
    spec = importlib.util.spec_from_file_location("agrosim._dop853_coefficients", path)
    if spec is None or spec.loader is None or not path.is_file():  # pragma: no cover
        from scipy.integrate._ivp import dop853_coefficients

        return dop853_coefficients
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@numba.njit(cache=True, inline="always")
def _command(x, cc, t, out):
    """The piecewise polynomial (breaks ``x``, coefficients ``cc`` (k, m, 6)) at ``t``."""
    m = x.shape[0] - 1
    i = np.searchsorted(x, t, side="right") - 1
    i = min(max(i, 0), m - 1)
    dx = t - x[i]
    for j in range(6):
        v = 0.0
        for k in range(cc.shape[0]):
            v = v * dx + cc[k, i, j]
        out[j] = v


@numba.njit(cache=True, inline="always")
def _rhs(p, printed, x, cc, t, y, cmd, out):
    """ẏ of y = (θ, θ̇) at t: the velocities, then the accelerations of the link equations."""
    _command(x, cc, t, cmd)
    out[0], out[1], out[2] = y[3], y[4], y[5]
    accel(p, y[:3], y[3:], cmd[:3], cmd[3:], printed, out[3:])


@numba.njit(cache=True, inline="always")
def _rms(v, scale):
    s = 0.0
    for i in range(v.shape[0]):
        r = v[i] / scale[i]
        s += r * r
    return math.sqrt(s / v.shape[0])


@numba.njit(cache=True)
def integrate_piece(p, printed, y0, t0, t1, t_eval, x, cc, rtol, atol, A, B, C, E3, E5, y_out):
    """Integrate one smooth piece of the motion from ``t0`` to ``t1``.

    Args:
        p: The case's parameter row (:mod:`agrosim.engines.kernel`'s layout).
        printed: Use eqs (1)–(3) as printed instead of the derived equations.
        y0: State (θ, θ̇) at ``t0`` (6,) [rad, rad/s].
        t0: Start of the piece [s].
        t1: End of the piece [s].
        t_eval: Increasing output times in (t0, t1], the last one ``t1`` (n,) [s].
        x: Breaks of the piece's command polynomial (m + 1,) [s].
        cc: Its coefficients (k, m, 6): θ_cmd [rad], θ̇_cmd [rad/s].
        rtol: Relative tolerance.
        atol: Absolute tolerance [rad, rad/s].
        A: DOP853's stage coefficients (12, 12) (scipy's ``A`` without the dense-output rows).
        B: Its weights of the order-8 solution (12,).
        C: Its stage times (12,).
        E3: Its order-3 error estimator (13,).
        E5: Its order-5 error estimator (13,).
        y_out: (n, 6) output, the state at each of ``t_eval``.

    Returns:
        (status, right-hand-side evaluations, accepted steps, time reached [s]).
    """
    n_stages = B.shape[0]
    K = np.zeros((n_stages + 1, 6))
    cmd = np.empty(6)
    y = y0.copy()
    ys = np.empty(6)
    y_new = np.empty(6)
    f = np.empty(6)
    scale = np.empty(6)
    err5 = np.empty(6)
    err3 = np.empty(6)
    nfev, steps = 0, 0
    t = t0
    _rhs(p, printed, x, cc, t, y, cmd, f)
    nfev += 1
    # The initial step (select_initial_step, order 7).
    interval = t1 - t0
    for i in range(6):
        scale[i] = atol + abs(y[i]) * rtol
    d0, d1 = _rms(y, scale), _rms(f, scale)
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, interval)
    for i in range(6):
        ys[i] = y[i] + h0 * f[i]
    _rhs(p, printed, x, cc, t + h0, ys, cmd, K[1])
    nfev += 1
    for i in range(6):
        K[1, i] -= f[i]
    d2 = _rms(K[1], scale) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    h_abs = min(100.0 * h0, h1, interval)
    k_out = 0
    while k_out < t_eval.shape[0]:
        target = t_eval[k_out]
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        h_abs = max(h_abs, min_step)
        rejected = False
        while True:
            if h_abs < min_step:
                return TOO_SMALL_STEP, nfev, steps, t
            t_new = t + h_abs
            if t_new > target:
                t_new = target
            h = t_new - t
            # One step of the pair (scipy's rk_step).
            for i in range(6):
                K[0, i] = f[i]
            for s in range(1, n_stages):
                for i in range(6):
                    acc = 0.0
                    for j in range(s):
                        acc += A[s, j] * K[j, i]
                    ys[i] = y[i] + h * acc
                _rhs(p, printed, x, cc, t + C[s] * h, ys, cmd, K[s])
            for i in range(6):
                acc = 0.0
                for j in range(n_stages):
                    acc += B[j] * K[j, i]
                y_new[i] = y[i] + h * acc
            _rhs(p, printed, x, cc, t + h, y_new, cmd, K[n_stages])
            nfev += n_stages
            finite = True
            for i in range(6):
                if not math.isfinite(y_new[i]):
                    finite = False
            if not finite:
                return NOT_FINITE, nfev, steps, t
            # The error norm (DOP853._estimate_error_norm).
            e5, e3 = 0.0, 0.0
            for i in range(6):
                sc = atol + max(abs(y[i]), abs(y_new[i])) * rtol
                a5, a3 = 0.0, 0.0
                for j in range(n_stages + 1):
                    a5 += K[j, i] * E5[j]
                    a3 += K[j, i] * E3[j]
                err5[i], err3[i] = a5 / sc, a3 / sc
                e5 += err5[i] * err5[i]
                e3 += err3[i] * err3[i]
            if e5 == 0.0 and e3 == 0.0:
                error_norm = 0.0
            else:
                error_norm = abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * 6.0)
            if error_norm < 1.0:
                if error_norm == 0.0:
                    factor = MAX_FACTOR
                else:
                    factor = min(MAX_FACTOR, SAFETY * error_norm**ERROR_EXPONENT)
                if rejected:
                    factor = min(1.0, factor)
                h_abs = abs(h) * factor
                break
            h_abs = abs(h) * max(MIN_FACTOR, SAFETY * error_norm**ERROR_EXPONENT)
            rejected = True
        steps += 1
        t = t_new
        for i in range(6):
            y[i] = y_new[i]
            f[i] = K[n_stages, i]
        if t == target:
            for i in range(6):
                y_out[k_out, i] = y[i]
            k_out += 1
    return OK, nfev, steps, t

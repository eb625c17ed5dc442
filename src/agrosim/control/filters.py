"""The deflection filter of a damped spring, c ė + k e = f(t), solved exactly for cubic forcing.

Both feedforwards need it: the paper's ``relative`` damper (τ = k e + c ė, e = θ_c − θ_r) and the
two-inertia drive with transmission damping (τ_s = k e + c_t ė, e = θ − q). The forcing f is a
piecewise cubic (a :class:`scipy.interpolate.PPoly` of the link torque along the reference, its
cells split at the profile's breakpoints, where f may jump); on each cell the solution is the
particular solution plus a decaying homogeneous one,

    e(t) = e_p(t) + (e(x_i) − e_p(x_i)) exp(−λ (t − x_i)),   λ = k / c,
    e_p = (1/k) Σ_j (−c/k)^j f⁽ʲ⁾,  j = 0 … 3  (the series of (1 + (c/k) d/dt)⁻¹, finite),

which is exact: no time step, and e is continuous across the cells even where f jumps. Before
t = 0 the system rests under the constant ``f_before`` (e = f_before/k; f may jump at 0, as the
trapezoid's acceleration does); after the last cell f is the constant ``f_after``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from scipy.interpolate import PPoly

Array = NDArray[np.float64]


def _particular(coeffs: Array, a: Array) -> Array:
    """Coefficients of k·e_p = f + a f' + a² f'' + a³ f''' for cubic cells.

    ``coeffs`` (4, m, n) are PPoly's (highest power first, in (t − x_i)); ``a`` (n,) is −c/k.
    """
    c3, c2, c1, c0 = coeffs
    return np.stack(
        [
            c3,
            c2 + 3 * a * c3,
            c1 + 2 * a * c2 + 6 * a**2 * c3,
            c0 + a * c1 + 2 * a**2 * c2 + 6 * a**3 * c3,
        ]
    )


class FirstOrderFilter:
    """e(t) and ė(t) of c ė + k e = f(t) per channel, exact for piecewise-cubic f (module doc)."""

    def __init__(self, forcing: PPoly, k: Array, c: Array, f_before: Array, f_after: Array) -> None:
        """Solve the filter once, cell by cell, from rest at e(0) = f_before/k.

        Args:
            forcing: f on [x_0 = 0, x_m] as a cubic PPoly with coefficients (4, m, n).
            k: Stiffness per channel (n,) [N·m/rad], > 0.
            c: Damping per channel (n,) [N·m·s/rad], ≥ 0 (0: e = f/k, no filter).
            f_before: The constant forcing before x_0 (n,) [N·m]: the rest state.
            f_after: The constant forcing after x_m (n,) [N·m].
        """
        from scipy.interpolate import PPoly

        if forcing.c.shape[0] != 4:
            raise ValueError("the forcing must be a cubic PPoly")
        self._x = np.asarray(forcing.x, dtype=float)
        k, c = np.asarray(k, dtype=float), np.asarray(c, dtype=float)
        self._k = k
        # λ = k/c; a channel without damper (c = 0) follows its spring at once, e = f/k: its
        # homogeneous part decays instantly (decay factor 0, no rate), and e_p = f/k exactly.
        self._rigid = c == 0
        self._lam = np.where(self._rigid, 0.0, k / np.where(self._rigid, 1.0, c))
        self._p = PPoly.construct_fast(_particular(forcing.c, -c / k) / k, self._x)
        self._after = np.asarray(f_after, dtype=float) / k
        starts = self._p(self._x[:-1])  # e_p at each cell's start (its own coefficients)
        # e_p at a cell's end from that cell's polynomial (not the next cell's, where f jumps):
        width = np.diff(self._x)
        w, cc = width[:, None], self._p.c
        ends = ((cc[0] * w + cc[1]) * w + cc[2]) * w + cc[3]
        decay = self._decay(width[:, None])
        e = np.empty((self._x.size, self._k.size))
        e[0] = np.asarray(f_before, dtype=float) / self._k
        for i in range(width.size):
            e[i + 1] = ends[i] + (e[i] - starts[i]) * decay[i]
        self._e, self._start = e, starts

    def _decay(self, tau: Array) -> Array:
        """exp(−λτ) per channel for τ ≥ 0; 0 for a channel without damper (λ = ∞)."""
        return np.where(self._rigid, 0.0, np.exp(-self._lam * tau))

    def __call__(self, t: Array) -> tuple[Array, Array]:
        """(e, ė) at times ``t`` (any shape), each ``t.shape + (n,)``."""
        t = np.asarray(t, dtype=float)
        flat = t.reshape(-1)
        x, n = self._x, self._k.size
        i = np.clip(np.searchsorted(x, flat, side="right") - 1, 0, x.size - 2)
        tau = (flat - x[i])[:, None]
        decay = self._decay(tau)
        c = self._p.c[:, i]  # (4, N, n): the cell's own polynomial, also at its end point
        ep = ((c[0] * tau + c[1]) * tau + c[2]) * tau + c[3]
        dep = (3 * c[0] * tau + 2 * c[1]) * tau + c[2]
        h0 = self._e[i] - self._start[i]
        e, ed = ep + h0 * decay, dep - self._lam * h0 * decay
        before, after = flat < x[0], flat > x[-1]
        e[before], ed[before] = self._e[0], 0.0
        if after.any():
            d = self._decay((flat[after] - x[-1])[:, None])
            h = self._e[-1] - self._after
            e[after], ed[after] = self._after + h * d, -self._lam * h * d
        return e.reshape((*t.shape, n)), ed.reshape((*t.shape, n))

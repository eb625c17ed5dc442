"""Piecewise Chebyshev interpolation of a command that is analytic between its breakpoints.

Each smooth piece is cut into cells; on each cell the function is interpolated at the Chebyshev
points of the first kind (all strictly inside the cell, so a function that steps at a breakpoint
is sampled from the piece's own side) and kept as a polynomial in the cell's local variable
x ∈ [−1, 1], evaluated by Horner's rule. For a function analytic on the cell the error falls
geometrically with the degree (Trefethen, *Approximation Theory and Approximation Practice*,
SIAM 2013, ch. 8): at the degrees used here it is at rounding level (the tests measure it).
Unlike a spline, the interpolant has no kinks inside a piece that an adaptive solver would have
to resolve, and it costs a few multiply-adds per sample instead of the function's own work.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence

import numpy as np
from numpy.polynomial import chebyshev
from numpy.typing import NDArray

Array = NDArray[np.float64]


def _monomials(x: Array, samples: Array) -> Array:
    """Cells' interpolants as monomial coefficients in x, highest power first, (cells, n, m)."""
    n = x.size
    T = np.cos(np.outer(np.arange(n), np.arccos(x)))  # T_j(x_i)
    cheb = (2.0 / n) * np.einsum("ji,cin->cjn", T, samples)
    cheb[:, 0] /= 2
    conv = np.zeros((n, n))
    for j in range(n):
        poly = chebyshev.cheb2poly(np.eye(n)[j])
        conv[j, : poly.size] = poly
    return np.einsum("jm,cjn->cmn", conv, cheb)[:, ::-1]


class PiecewiseChebyshev:
    """f on [edges[0], edges[-1]], one set of cells per piece between consecutive edges."""

    def __init__(
        self,
        f: Callable[[Array], Array],
        edges: Sequence[float],
        cell_s: float,
        degree: int,
    ) -> None:
        """Sample ``f`` (vectorised: times (n,) → values (n, m)) and build the cells.

        Args:
            f: The function, analytic inside each piece.
            edges: Sorted piece boundaries [s] (the breakpoints, with the start and the end).
            cell_s: Longest cell [s].
            degree: Polynomial degree per cell.
        """
        lows, highs = [], []
        for lo, hi in itertools.pairwise(edges):
            if hi <= lo:
                continue
            n = max(1, math.ceil((hi - lo) / cell_s))
            e = np.linspace(lo, hi, n + 1)
            lows.append(e[:-1])
            highs.append(e[1:])
        lo_c, hi_c = np.concatenate(lows), np.concatenate(highs)
        self._mid, self._half = 0.5 * (lo_c + hi_c), 0.5 * (hi_c - lo_c)
        self._starts = lo_c
        k = degree + 1
        x = np.cos(np.pi * (np.arange(k) + 0.5) / k)
        t = self._mid[:, None] + self._half[:, None] * x[None, :]
        samples = f(t.reshape(-1)).reshape((*t.shape, -1))
        # (k, cells, m): one contiguous (cells, m) block per power, gathered one at a time
        self._mono = np.ascontiguousarray(np.moveaxis(_monomials(x, samples), 1, 0))

    def __call__(self, t: Array) -> Array:
        """Values at times ``t`` (n,), (n, m); a time on a boundary belongs to the later cell."""
        t = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(self._starts, t, side="right") - 1, 0, self._starts.size - 1)
        x = np.clip((t - self._mid[i]) / self._half[i], -1.0, 1.0)[:, None]
        v = self._mono[0][i]
        for c in self._mono[1:]:
            v *= x
            v += c[i]
        return v

    def ppoly(self) -> tuple[Array, Array]:
        """The cells as a piecewise polynomial in ``scipy.interpolate.PPoly``'s layout.

        Returns:
            (breaks (cells + 1,) [s], coefficients (degree + 1, cells, m)): on cell i the value is
            Σ_k c[k, i] (t − breaks[i])^(degree − k), highest power first — each cell's polynomial
            in x = (t − mid)/half re-expanded about its start, τ = t − start, x = τ/half − 1
            (Horner's rule on the polynomials).
        """
        k = self._mono.shape[0]
        half = self._half[:, None]
        out = np.zeros_like(self._mono)  # ascending powers of τ while it is built
        for a in self._mono:  # highest power of x first
            shifted = np.zeros_like(out)
            shifted[1:] = out[:-1] / half  # · τ/half
            out = shifted - out  # · (τ/half − 1)
            out[0] += a  # + a
        breaks = np.append(self._starts, self._mid[-1] + self._half[-1])
        return breaks, np.ascontiguousarray(out[::-1][:k])

    def scalar(self, t: float) -> Array:
        """The value at one time (m,), for integrators that ask one time at a time."""
        i = min(
            max(int(np.searchsorted(self._starts, t, side="right")) - 1, 0), self._starts.size - 1
        )
        xx = min(max((t - self._mid[i]) / self._half[i], -1.0), 1.0)
        v = self._mono[0, i].copy()
        for c in self._mono[1:]:
            v = v * xx + c[i]
        return v

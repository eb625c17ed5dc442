"""Truncated Taylor series ("jets") in time, for exact higher derivatives of smooth functions.

A jet of order K at time t0 holds the Taylor coefficients x_k = x⁽ᵏ⁾(t0)/k!, k = 0 … K, of a
function x(t0 + τ) = Σ x_k τ^k + O(τ^(K+1)). Sums, products, sin and cos of jets are again jets
(truncated Cauchy products; for sin/cos the recurrences k s_k = Σ_j j u_j c_(k−j),
k c_k = −Σ_j j u_j s_(k−j); A. Griewank, A. Walther, "Evaluating Derivatives", 2nd ed., SIAM
2008, ch. 13, Taylor coefficient propagation). Derivatives obtained this way are exact up to
rounding: there is no step size.

Coefficients are stored as an array of shape (K+1, *batch); all operations broadcast over the
batch axes, so a jet can carry many sample times and the three joints at once. The kinematics
(:func:`agrosim.physics.kinematics.joint_jet`) and the dynamics
(:func:`agrosim.physics.dynamics.inverse_dynamics_jet`) use them for the exact derivatives of the
IK reference and of the link torque that the elastic-joint feedforward needs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


class Jet:
    """Truncated Taylor series with coefficients ``c`` of shape (order + 1, *batch)."""

    __slots__ = ("c",)
    __array_priority__ = 1000  # numpy scalars/arrays defer to Jet's reflected operators

    def __init__(self, coefficients: ArrayLike) -> None:
        self.c = np.asarray(coefficients, dtype=float)
        if self.c.ndim < 1:
            raise ValueError("a jet needs at least one coefficient")

    @classmethod
    def from_derivatives(cls, derivatives: ArrayLike) -> Jet:
        """Jet from the derivatives x, ẋ, ẍ, … stacked on the first axis."""
        d = np.asarray(derivatives, dtype=float)
        scale = np.array([1 / math.factorial(k) for k in range(d.shape[0])])
        return cls(d * scale.reshape((-1,) + (1,) * (d.ndim - 1)))

    @classmethod
    def constant(cls, value: ArrayLike, order: int) -> Jet:
        """The jet of a constant (all higher coefficients 0)."""
        v = np.asarray(value, dtype=float)
        c = np.zeros((order + 1, *v.shape))
        c[0] = v
        return cls(c)

    @property
    def order(self) -> int:
        """Highest Taylor coefficient held."""
        return self.c.shape[0] - 1

    @property
    def value(self) -> Array:
        """x(t0), shape batch."""
        return self.c[0]

    def derivatives(self) -> Array:
        """x⁽ᵏ⁾(t0) = k! x_k for k = 0 … order, shape (order + 1, *batch)."""
        f = np.array([math.factorial(k) for k in range(self.order + 1)], dtype=float)
        return self.c * f.reshape((-1,) + (1,) * (self.c.ndim - 1))

    def truncate(self, order: int) -> Jet:
        """The jet with coefficients up to ``order``."""
        return Jet(self.c[: order + 1])

    def dt(self) -> Jet:
        """d/dt of the series: coefficients (k + 1) x_(k+1), one order less."""
        if self.order == 0:
            raise ValueError("the time derivative of an order-0 jet is unknown")
        k = np.arange(1, self.order + 1, dtype=float).reshape((-1,) + (1,) * (self.c.ndim - 1))
        return Jet(self.c[1:] * k)

    def __getitem__(self, index: object) -> Jet:
        """Index the batch axes (the order axis is kept)."""
        if not isinstance(index, tuple):
            index = (index,)
        return Jet(self.c[(slice(None), *index)])

    # -- arithmetic -------------------------------------------------------------------------
    def _plus_constant(self, value: ArrayLike, sign: float = 1.0) -> Jet:
        v = np.asarray(value, dtype=float)
        c = sign * self.c
        c = np.broadcast_to(c, (c.shape[0], *np.broadcast_shapes(c.shape[1:], v.shape))).copy()
        c[0] = c[0] + v
        return Jet(c)

    def _match(self, other: Jet) -> tuple[Array, Array]:
        n = min(self.order, other.order) + 1
        return self.c[:n], other.c[:n]

    def __add__(self, other: Jet | ArrayLike) -> Jet:
        if not isinstance(other, Jet):
            return self._plus_constant(other)
        a, b = self._match(other)
        return Jet(a + b)

    __radd__ = __add__

    def __sub__(self, other: Jet | ArrayLike) -> Jet:
        if not isinstance(other, Jet):
            return self._plus_constant(-np.asarray(other, dtype=float))
        a, b = self._match(other)
        return Jet(a - b)

    def __rsub__(self, other: ArrayLike) -> Jet:
        return self._plus_constant(other, sign=-1.0)

    def __neg__(self) -> Jet:
        return Jet(-self.c)

    def __mul__(self, other: Jet | ArrayLike) -> Jet:
        if not isinstance(other, Jet):
            return Jet(self.c * np.asarray(other, dtype=float))
        a, b = self._match(other)
        n = a.shape[0]
        out = np.empty(np.broadcast_shapes(a.shape, b.shape))
        out[0] = a[0] * b[0]
        for k in range(1, n):  # the Cauchy product, one order at a time
            out[k] = (a[: k + 1] * b[k::-1]).sum(axis=0)
        return Jet(out)

    __rmul__ = __mul__

    def __truediv__(self, other: Jet | ArrayLike) -> Jet:
        if isinstance(other, Jet):
            raise TypeError("division by a jet is not needed here and not implemented")
        return Jet(self.c / np.asarray(other, dtype=float))

    def __pow__(self, n: int) -> Jet:
        if n != 2:
            raise ValueError("only squares are implemented")
        return self * self


def sin_cos(u: Jet) -> tuple[Jet, Jet]:
    """(sin u, cos u) as jets, by the recurrences in the module doc."""
    n = u.order + 1
    s = np.empty_like(u.c)
    c = np.empty_like(u.c)
    s[0], c[0] = np.sin(u.c[0]), np.cos(u.c[0])
    shape = (-1,) + (1,) * (u.c.ndim - 1)
    ju = np.arange(n, dtype=float).reshape(shape) * u.c  # j u_j
    for k in range(1, n):
        s[k] = (ju[1 : k + 1] * c[k - 1 :: -1][:k]).sum(axis=0) / k
        c[k] = -(ju[1 : k + 1] * s[k - 1 :: -1][:k]).sum(axis=0) / k
    return Jet(s), Jet(c)


def stack(jets: Sequence[Jet], axis: int = -1) -> Jet:
    """Stack jets of equal order along a new batch axis (``axis`` counts batch axes only)."""
    order = min(j.order for j in jets)
    cs = [j.c[: order + 1] for j in jets]
    ax = axis if axis < 0 else axis + 1
    return Jet(np.stack(cs, axis=ax))

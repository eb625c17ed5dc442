"""Command shaping for the compliant drives: what the drive is told, so that the link follows.

The paper's setup (``none``) commands each drive with the IK reference θ_r; the compliance then
leaves a static sag and a speed-dependent lag. The compensations compute the drive command θ_c
from a *controller model* — the nominal arm, possibly wrong (``controller_mass_scale``,
``controller_stiffness_scale``, and it never knows a payload):

* ``static``: θ_c = θ_r + K⁻¹ G(θ_r), the static-deflection pre-compensation (G from Pinocchio).
* ``feedforward``: inversion of the compliant-joint model, in which the link angle is a flat
  output: the link must receive τ = M θ̈_r + h + G = ``pinocchio.rnea``(θ_r, θ̇_r, θ̈_r). With the
  ``absolute`` damper τ = k(θ_c − θ_r) − c θ̇_r, so θ_c = θ_r + K⁻¹(τ + c θ̇_r). With the
  ``relative`` damper τ = k e + c ė for e = θ_c − θ_r, a stable first-order filter per joint,
  integrated exactly for a piecewise-linear τ from e(0) = K⁻¹G(θ_r(0)), the arm at rest.
* ``feedback``: ``feedforward`` plus link-side feedback, θ_c = θ_ff + γ(θ_r − θ), the drive's
  setpoint corrected by the measured link-angle error — what a practitioner adds because a
  feedforward is only as good as its model. Since the correction is linear in θ it is realised
  exactly as an equivalent drive: stiffness k(1 + γ) (and, with the relative damper, damping
  c(1 + γ)) commanded (θ_ff + γ θ_r)/(1 + γ), so every engine runs it unchanged.

The Pinocchio torques are evaluated on nodes :data:`TORQUE_NODE_S` apart along each smooth piece
of the reference and interpolated by cubic splines (:class:`PiecewiseTorque`), built once per
command.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from agrosim.model import ArmParameters
from agrosim.scenario import Scenario
from agrosim.scenario.segments import ReferenceMotion

if TYPE_CHECKING:  # imported where used: the paper's setup (no compensation) needs neither
    import pinocchio as pin
    from scipy.interpolate import CubicSpline

Array = NDArray[np.float64]
TorqueFunction = Callable[[Array, Array, Array], Array]

TORQUE_NODE_S = 2e-3
"""Spacing of the Pinocchio evaluations along the reference [s]. Between them the torque is
cubic-spline interpolated, piece by piece between the profile's breakpoints (where the
trapezoid's acceleration, and so the torque, jumps). The interpolation error, O(h⁴ τ⁗), is
largest next to the ramps' ends and measures 1.1e-8 / 2.4e-7 / 4.0e-6 N·m on variants I / II / III,
at most 2.3e-8 of the largest torque (tests/test_compensation.py); through the drive's stiffness
that is 1.6e-10 rad. A per-step loop over Pinocchio would cost seconds on long paths."""
FILTER_STEP_S = 1.25e-4
"""Grid of the relative-damper feedforward filter [s]; its result is interpolated (O(h⁴))."""


@functools.lru_cache(maxsize=16)
def controller_model(model_file: str, mass_scale: float) -> pin.Model:
    """The controller's Pinocchio model: the file's arm with link masses and inertias scaled."""
    import pinocchio as pin

    from agrosim.model.pinocchio import load_pinocchio

    model = load_pinocchio(Path(model_file))
    for i in range(1, model.njoints):
        Y = model.inertias[i]
        model.inertias[i] = pin.Inertia(Y.mass * mass_scale, Y.lever, Y.inertia * mass_scale)
    return model


def rnea_function(model: pin.Model) -> TorqueFunction:
    """τ(q, q̇, q̈) = ``pinocchio.rnea`` row by row, (n, 3) [N·m]."""
    import pinocchio as pin

    data = model.createData()

    def f(q: Array, qd: Array, qdd: Array) -> Array:
        return np.array(
            [pin.rnea(model, data, a, b, c) for a, b, c in zip(q, qd, qdd, strict=True)]
        )

    return f


def gravity_function(model: pin.Model) -> TorqueFunction:
    """G(q) = ``pinocchio.computeGeneralizedGravity`` row by row, (n, 3) [N·m]."""
    import pinocchio as pin

    data = model.createData()

    def f(q: Array, _qd: Array, _qdd: Array) -> Array:
        return np.array([pin.computeGeneralizedGravity(model, data, a) for a in q])

    return f


class PiecewiseTorque:
    """A torque along a reference motion: exact at rest, cubic splines on each smooth piece.

    Built once: the nodes of each piece depend only on the piece, never on the times asked for.
    """

    def __init__(self, reference: ReferenceMotion, arm: ArmParameters, f: TorqueFunction) -> None:
        from scipy.interpolate import CubicSpline

        self._edges = (0.0, *reference.breakpoints_s)
        rest = reference.at(arm, np.array([-1.0, self._edges[-1] + 1.0]))
        self._before, self._after = f(rest[1], rest[2], rest[3])
        self._pieces: list[CubicSpline] = []
        for lo, hi in itertools.pairwise(self._edges):
            nodes = np.linspace(lo, hi, max(4, int(np.ceil((hi - lo) / TORQUE_NODE_S)) + 1))
            inner = nodes.copy()
            inner[0], inner[-1] = lo + 1e-9, hi - 1e-9  # each piece's own one-sided limits
            _, q, qd, qdd = reference.at(arm, inner)
            self._pieces.append(CubicSpline(nodes, f(q, qd, qdd), axis=0))

    def __call__(self, t: Array) -> tuple[Array, Array]:
        """Values and time derivatives at times ``t`` (any shape), each ``t.shape + (3,)``."""
        t = np.asarray(t, dtype=float)
        flat = t.reshape(-1)
        val, der = np.empty((flat.size, 3)), np.zeros((flat.size, 3))
        val[flat < 0] = self._before
        val[flat > self._edges[-1]] = self._after
        inside = np.flatnonzero((flat >= 0) & (flat <= self._edges[-1]))
        # Piece i holds [edge_i, edge_i+1); the last one its end too. Group the times by piece
        # (one sort), so that a motion of many pieces costs O(n log n), not O(n × pieces).
        piece = np.clip(
            np.searchsorted(self._edges, flat[inside], side="right") - 1, 0, len(self._pieces) - 1
        )
        order = np.argsort(piece, kind="stable")
        bounds = np.searchsorted(piece[order], np.arange(len(self._pieces) + 1))
        for i in np.flatnonzero(np.diff(bounds)):
            sel = inside[order[bounds[i] : bounds[i + 1]]]
            val[sel], der[sel] = self._pieces[i](flat[sel]), self._pieces[i](flat[sel], 1)
        return val.reshape((*t.shape, 3)), der.reshape((*t.shape, 3))


class RelativeFilter:
    """e = θ_c − θ_r solving c ė + k e = τ(t) for the relative damper, and ė, at any time.

    Exact for τ linear between the nodes of a grid of :data:`FILTER_STEP_S` (a linear recurrence,
    run by ``scipy.signal.lfilter``); e and ė between nodes by cubic Hermite interpolation. It
    starts from e(0) = K⁻¹G(θ_r(0)), the static deflection of the arm at rest. The grid covers the
    run up to ``end_s`` and is extended if a later time is asked for.
    """

    def __init__(
        self,
        reference: ReferenceMotion,
        arm: ArmParameters,
        model: pin.Model,
        k: Array,
        c: Array,
        end_s: float,
    ) -> None:
        import pinocchio as pin

        self._tau = PiecewiseTorque(reference, arm, rnea_function(model))
        q0 = reference.at(arm, np.zeros(1))[1][0]
        self._e0 = pin.computeGeneralizedGravity(model, model.createData(), q0) / k
        # λ = k/c; a joint without damper (c = 0) follows its spring at once: e = τ/k (λ = ∞).
        self._k = k
        self._lam = np.where(c > 0, k / np.where(c > 0, c, 1.0), np.inf)
        self._build(end_s)

    def _build(self, end_s: float) -> None:
        from scipy.interpolate import CubicHermiteSpline
        from scipy.signal import lfilter

        n = int(np.ceil(max(end_s, FILTER_STEP_S) / FILTER_STEP_S)) + 1
        grid = FILTER_STEP_S * np.arange(n, dtype=np.float64)
        tau, tau_dot = self._tau(grid)
        u = tau / self._k  # τ/k at the nodes
        lam = self._lam
        alpha = np.exp(-lam * FILTER_STEP_S)
        slope = np.diff(u, axis=0) / FILTER_STEP_S
        # e[i+1] = α e[i] + b[i], the exact step for u linear on [t_i, t_i+1] (for λ = ∞:
        # α = 0 and b = u[i+1], so e = u at every node).
        b = u[1:] - slope / lam + (slope / lam - u[:-1]) * alpha
        e = np.empty_like(u)
        e[0] = self._e0
        for j in range(3):
            e[1:, j], _ = lfilter([1.0], [1.0, -alpha[j]], b[:, j], zi=[alpha[j] * self._e0[j]])
        # ė = (τ − k e)/c at the nodes (right-limits, with τ as sampled); τ̇/k where c = 0.
        with np.errstate(invalid="ignore"):
            ed = np.where(np.isinf(lam), tau_dot / self._k, lam * (u - e))
        self._end = float(grid[-1])
        self._spline = CubicHermiteSpline(grid, e, ed, axis=0)
        self._rate = self._spline.derivative()

    def __call__(self, t: Array) -> tuple[Array, Array]:
        """(e, ė) at times ``t`` (≥ 0), each ``t.shape + (3,)``."""
        t = np.asarray(t, dtype=float)
        if t.size and float(np.max(t)) > self._end:
            self._build(2 * float(np.max(t)))
        flat = t.reshape(-1)
        shape = (*t.shape, 3)
        return self._spline(flat).reshape(shape), self._rate(flat).reshape(shape)


def effective_drive(scenario: Scenario, arm: ArmParameters) -> tuple[Array, Array]:
    """(k, c) [N·m/rad], [N·m·s/rad] that the engines simulate.

    The drive's own, or for ``feedback`` the equivalent drive's k(1 + γ) and, with the relative
    damper, c(1 + γ).
    """
    k, c = scenario.drive_parameters(arm)
    if scenario.compensation != "feedback":
        return k, c
    g = scenario.feedback_gain
    return k * (1 + g), (c * (1 + g) if scenario.damper == "relative" else c)

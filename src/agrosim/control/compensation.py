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
  solved exactly for the piecewise-cubic τ below (:mod:`agrosim.control.filters`) from
  e(0) = K⁻¹G(θ_r(0)), the arm at rest.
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

from agrosim.control.filters import FirstOrderFilter
from agrosim.model import ArmParameters
from agrosim.scenario import Scenario
from agrosim.scenario.segments import ReferenceMotion

if TYPE_CHECKING:  # imported where used: the paper's setup (no compensation) needs neither
    import pinocchio as pin
    from scipy.interpolate import CubicSpline, PPoly

Array = NDArray[np.float64]
TorqueFunction = Callable[[Array, Array, Array], Array]

TORQUE_NODE_S = 2e-3
"""Spacing of the Pinocchio evaluations along the reference [s]. Between them the torque is
cubic-spline interpolated, piece by piece between the profile's breakpoints (where the
trapezoid's acceleration, and so the torque, jumps). The interpolation error, O(h⁴ τ⁗), is
largest next to the ramps' ends and measures 1.1e-8 / 2.4e-7 / 4.0e-6 N·m on variants I / II / III,
at most 2.3e-8 of the largest torque (tests/test_compensation.py); through the drive's stiffness
that is 1.6e-10 rad. A per-step loop over Pinocchio would cost seconds on long paths."""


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

    @property
    def before(self) -> Array:
        """The torque at rest before the motion (3,) [N·m]."""
        return np.asarray(self._before, dtype=float)

    @property
    def after(self) -> Array:
        """The torque at rest after the motion (3,) [N·m]."""
        return np.asarray(self._after, dtype=float)

    def ppoly(self) -> PPoly:
        """The pieces as one cubic PPoly over [0, T] (jumps between pieces kept)."""
        from scipy.interpolate import PPoly

        x = np.concatenate([p.x[:-1] for p in self._pieces] + [self._pieces[-1].x[-1:]])
        return PPoly.construct_fast(np.concatenate([p.c for p in self._pieces], axis=1), x)


class RelativeFilter:
    """e = θ_c − θ_r solving c ė + k e = τ(t) for the relative damper, and ė, at any time.

    Exact for the piecewise-cubic τ of :class:`PiecewiseTorque`
    (:class:`~agrosim.control.filters.FirstOrderFilter`): no time grid, and e stays continuous
    where the trapezoid's acceleration steps make τ jump. It starts from e(0) = K⁻¹G(θ_r(0)),
    the static deflection of the arm at rest, and after the motion relaxes to K⁻¹G(θ_r(T)).
    """

    def __init__(self, tau: PiecewiseTorque, k: Array, c: Array) -> None:
        self._tau = tau
        self._filter = FirstOrderFilter(self._tau.ppoly(), k, c, self._tau.before, self._tau.after)

    def __call__(self, t: Array) -> tuple[Array, Array]:
        """(e, ė) at times ``t``, each ``t.shape + (3,)``."""
        return self._filter(np.asarray(t, dtype=float))


@functools.lru_cache(maxsize=64)
def torque_along(
    reference: ReferenceMotion, arm: ArmParameters, model_file: str, mass_scale: float, kind: str
) -> PiecewiseTorque:
    """The controller's ``rnea`` (``kind = "rnea"``) or gravity torque along a reference.

    Built once per reference and controller model: the compensations of a sweep's cases that
    differ only in the plant (a payload, the drive's own values) share it.
    """
    model = controller_model(model_file, mass_scale)
    f = rnea_function(model) if kind == "rnea" else gravity_function(model)
    return PiecewiseTorque(reference, arm, f)


@functools.lru_cache(maxsize=64)
def relative_filter(
    reference: ReferenceMotion,
    arm: ArmParameters,
    model_file: str,
    mass_scale: float,
    k: tuple[float, float, float],
    c: tuple[float, float, float],
) -> RelativeFilter:
    """The relative damper's deflection filter, built once per reference and controller."""
    tau = torque_along(reference, arm, model_file, mass_scale, "rnea")
    return RelativeFilter(tau, np.array(k), np.array(c))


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

"""Command shaping for the compliant drives: what the drive is told, so that the link follows.

The paper's setup (``none``) commands each drive with the IK reference θ_r; the compliance then
leaves a static sag and a speed-dependent lag. The remedies compute the drive command θ_c from a
*controller model* — the nominal arm, possibly wrong (``controller_mass_scale``,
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
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import replace

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from agrosim.model import ArmParameters

COMPENSATIONS = ("none", "static", "feedforward", "feedback")
DEFAULT_FEEDBACK_GAIN = 4.0
"""γ of the ``feedback`` remedy: the link-angle error is fed back at 4× the drive's stiffness."""
ODE_STEP_S = 1.25e-4
"""Grid of the relative-damper feedforward filter [s]; its result is interpolated (O(h⁴))."""

Array = NDArray[np.float64]


@functools.lru_cache(maxsize=16)
def _controller_pinocchio(mass_scale: float) -> pin.Model:
    from agrosim.pinocchio_model import load_pinocchio

    model = load_pinocchio()
    for i in range(1, model.njoints):
        Y = model.inertias[i]
        model.inertias[i] = pin.Inertia(Y.mass * mass_scale, Y.lever, Y.inertia * mass_scale)
    return model


def controller_arm(arm: ArmParameters, mass_scale: float) -> ArmParameters:
    """The controller's belief about the arm: link masses and inertias scaled."""
    s = mass_scale
    return replace(
        arm,
        m2=arm.m2 * s,
        m3=arm.m3 * s,
        J_Y1=arm.J_Y1 * s,
        J_X2=arm.J_X2 * s,
        J_Y2=arm.J_Y2 * s,
        J_Z2=arm.J_Z2 * s,
        J_X3=arm.J_X3 * s,
        J_Y3=arm.J_Y3 * s,
        J_Z3=arm.J_Z3 * s,
    )


TORQUE_NODE_S = 2e-3
"""Spacing of the Pinocchio evaluations along the reference [s]. Between them the torque is
cubic-spline interpolated, piece by piece between the profile's breakpoints (where the
trapezoid's acceleration, and so the torque, jumps); the interpolation error, O(h⁴ τ⁗), is
below 1e-9 N·m here, while the per-step loop over Pinocchio costs seconds on long paths."""


def _pinocchio_along(scenario, arm: ArmParameters, t: Array, f) -> tuple[Array, Array]:
    """f(q, q̇, q̈) → (n, 3), a Pinocchio call per node, along the reference at times ``t``.

    Returns the values and their time derivatives at ``t``, each (n, 3): exact at rest before
    and after the motion, cubic splines on each smooth piece of the motion.
    """
    from scipy.interpolate import CubicSpline

    t = np.asarray(t, dtype=float).reshape(-1)
    val, der = np.empty((t.size, 3)), np.zeros((t.size, 3))
    ta, tb, T = scenario.path.profile.breakpoints_s
    for when, sel in ((-1.0, t < 0), (T + 1.0, t > T)):  # at rest: constant
        if sel.any():
            _, q, qd, qdd = scenario.reference(arm, np.array([when]))
            val[sel] = f(q, qd, qdd)[0]
    edges = sorted({0.0, ta, tb, T})
    for i, (lo, hi) in enumerate(itertools.pairwise(edges)):
        last = i == len(edges) - 2
        sel = (t >= lo) & ((t <= hi) if last else (t < hi))
        if not sel.any() or hi <= lo:
            continue
        nodes = np.linspace(lo, hi, max(4, int(np.ceil((hi - lo) / TORQUE_NODE_S)) + 1))
        inner = nodes.copy()
        inner[0], inner[-1] = lo + 1e-9, hi - 1e-9  # each piece's own one-sided limits
        _, q, qd, qdd = scenario.reference(arm, inner)
        spline = CubicSpline(nodes, f(q, qd, qdd), axis=0)
        val[sel], der[sel] = spline(t[sel]), spline(t[sel], 1)
    return val, der


def _rnea(model: pin.Model):
    data = model.createData()

    def f(q: Array, qd: Array, qdd: Array) -> Array:
        return np.array(
            [pin.rnea(model, data, a, b, c) for a, b, c in zip(q, qd, qdd, strict=True)]
        )

    return f


def _gravity(model: pin.Model):
    data = model.createData()

    def f(q: Array, _qd: Array, _qdd: Array) -> Array:
        return np.array([pin.computeGeneralizedGravity(model, data, a) for a in q])

    return f


def shaped_command(scenario, arm: ArmParameters, t: Array) -> tuple[Array, Array]:
    """The effective drive command (θ_c, θ̇_c) at times ``t`` [s] for the scenario's remedy.

    For ``feedback`` it is the equivalent drive's command (see the module doc); pair it with
    :func:`effective_drive`. ``arm`` is the nominal arm (no payload).
    """
    mode = scenario.compensation
    t = np.asarray(t, dtype=float)
    _, q_r, qd_r, qdd_r = scenario.reference(arm, t)
    if mode == "none":
        return q_r, qd_r
    shape = q_r.shape
    k, c = scenario.drive_parameters(arm)
    k_c = k * scenario.controller_stiffness_scale
    model = _controller_pinocchio(float(scenario.controller_mass_scale))
    if mode == "static":
        G, G_dot = _pinocchio_along(scenario, arm, t, _gravity(model))
        return q_r + G.reshape(shape) / k_c, qd_r + G_dot.reshape(shape) / k_c
    if scenario.damping == "absolute":
        tau, tau_dot = _pinocchio_along(scenario, arm, t, _rnea(model))
        q_ff = q_r + (tau.reshape(shape) + c * qd_r) / k_c
        qd_ff = qd_r + (tau_dot.reshape(shape) + c * qdd_r) / k_c
    else:
        e, ed = _relative_filter(scenario, arm, model, k_c, c, t)
        q_ff, qd_ff = q_r + e, qd_r + ed
    if mode == "feedforward":
        return q_ff, qd_ff
    g = scenario.feedback_gain
    return (q_ff + g * q_r) / (1 + g), (qd_ff + g * qd_r) / (1 + g)


def _relative_filter(
    scenario,
    arm: ArmParameters,
    model: pin.Model,
    k: Array,
    c: Array,
    t: Array,
) -> tuple[Array, Array]:
    """E = θ_c − θ_r solving c ė + k e = τ(t), and ė, at times ``t``.

    Exact for τ linear between the nodes of a grid of :data:`ODE_STEP_S` (a linear recurrence,
    run by ``scipy.signal.lfilter``); e and ė at ``t`` by cubic Hermite interpolation of the
    nodes. It starts from e(0) = K⁻¹G(θ_r(0)), the static deflection of the arm at rest.
    """
    from scipy.interpolate import CubicHermiteSpline
    from scipy.signal import lfilter

    end = max(float(np.max(t)), ODE_STEP_S)
    n = int(np.ceil(end / ODE_STEP_S)) + 1
    grid = ODE_STEP_S * np.arange(n, dtype=np.float64)
    u = _pinocchio_along(scenario, arm, grid, _rnea(model))[0] / k  # τ/k at the nodes
    q0 = scenario.reference(arm, np.zeros(1))[1][0]
    e0 = pin.computeGeneralizedGravity(model, model.createData(), q0) / k
    lam = k / c
    alpha = np.exp(-lam * ODE_STEP_S)
    slope = np.diff(u, axis=0) / ODE_STEP_S
    # e[i+1] = α e[i] + b[i], the exact step for u linear on [t_i, t_i+1].
    b = u[1:] - slope / lam + (slope / lam - u[:-1]) * alpha
    e = np.empty_like(u)
    e[0] = e0
    for j in range(3):
        e[1:, j], _ = lfilter([1.0], [1.0, -alpha[j]], b[:, j], zi=[alpha[j] * e0[j]])
    ed = lam * (u - e)  # ė = (τ − k e)/c at the nodes (right-limits, with τ as sampled)
    spline = CubicHermiteSpline(grid, e, ed, axis=0)
    flat = t.reshape(-1)
    shape = (*t.shape, 3)
    return spline(flat).reshape(shape), spline.derivative()(flat).reshape(shape)


def effective_drive(scenario, arm: ArmParameters) -> tuple[Array, Array]:
    """(k, c) [N·m/rad], [N·m·s/rad] that the engines simulate.

    The drive's own, or for ``feedback`` the equivalent drive's k(1 + γ) and, with the relative
    damper, c(1 + γ).
    """
    k, c = scenario.drive_parameters(arm)
    if scenario.compensation != "feedback":
        return k, c
    g = scenario.feedback_gain
    return k * (1 + g), (c * (1 + g) if scenario.damping == "relative" else c)

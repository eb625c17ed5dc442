"""Compiled kernel of the batched analytic engine: one case's dynamics and RK4, in scalars.

The formulas are those of :mod:`agrosim.dynamics` written out per joint (the derivation is in its
module docstring; ``d121, d131, d232`` are the corrected paper coefficients generalised to any
centre of mass and axial inertia), so that numba can compile them into a loop over cases that
runs on every core. ``tests/test_batch.py`` checks these scalar terms against
:func:`agrosim.physics.dynamics.terms` at random states, and the whole engine against MuJoCo.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# Layout of one case's parameter row.
(
    J_Y1,
    J_X2,
    J_Y2,
    J_Z2,
    J_X3,
    J_Y3,
    J_Z3,
    M2,
    M3,
    R2,
    R3,
    L2,
    L3,
    LAM,
    G,
    K1,
    K2,
    K3,
    C1,
    C2,
    C3,
    RELATIVE,
    T_MOTION,
    T_END,
) = range(24)
N_PARAMS = 24


@numba.njit(cache=True, inline="always")
def terms_scalar(p, q1, q2, q3, w1, w2, w3, printed):
    """M11, M22, M23, M33, h1, h2, h3, G2, G3 of one state (derived, or eqs 1–3 as printed)."""
    s2, c2 = math.sin(q2), math.cos(q2)
    s3, c3 = math.sin(q3), math.cos(q3)
    s23, c23 = s2 * c3 + c2 * s3, c2 * c3 - s2 * s3  # the angle sums: two sin/cos fewer
    m2, m3, l2, l3, g = p[M2], p[M3], p[L2], p[L3], p[G]
    if printed:  # the paper's d_ijk: centre of mass at l/2, J_X = 0, and its printed signs
        d111 = (
            p[J_Y1]
            + p[J_Y2] * c2 * c2
            + p[J_Y3] * c23 * c23
            + 0.25 * m2 * l2 * l2 * c2 * c2
            + m3 * (l2 * l2 * c2 * c2 + l2 * l3 * c2 * c23 + 0.25 * l3 * l3 * c23 * c23)
        )
        d121 = (
            p[J_Y2] * s2 * c2
            + p[J_Y3] * s23 * c23
            + 0.25 * m2 * l2 * l2 * s2 * c2
            + m3
            * (
                l2 * l2 * s2 * c2
                + 0.5 * l2 * l3 * (s2 * c23 + c2 * s23)
                + 0.25 * l3 * l3 * s23 * c23
            )
        )
        d131 = p[J_Y3] * s23 * c23 + m3 * (0.5 * l2 * l3 * c2 * c23 + 0.25 * l3 * l3 * s23 * c23)
        d222 = (
            p[J_Z2] + p[J_Z3] + 0.25 * m2 * l2 * l2 + m3 * (l2 * l2 + l2 * l3 * c3 + 0.25 * l3 * l3)
        )
        d332 = p[J_Z3] + m3 * (0.5 * l2 * l3 * c3 + 0.25 * l3 * l3)
        d232 = 0.5 * m3 * l2 * l3 * s3
        d333 = 0.25 * m3 * l3 * l3 + p[J_Z3]
        h1 = -2.0 * w1 * w2 * d121 - 2.0 * w1 * w3 * d131
        h2 = -w1 * w1 * d121 + 2.0 * w2 * w3 * d232 + w3 * w3 * d232
        h3 = -w1 * w1 * d131
        g2 = (0.5 * m2 * l2 * c2 + m3 * (0.5 * l3 * c23 + l2 * c2)) * g
        g3 = 0.5 * m3 * l3 * c23 * g
        return d111, d222, d332, d333, h1, h2, h3, g2, g3
    return terms_derived(p, s2, c2, s3, c3, s23, c23, w1, w2, w3)


@numba.njit(cache=True, inline="always")
def terms_derived(p, s2, c2, s3, c3, s23, c23, w1, w2, w3):
    """M11, M22, M23, M33, h1, h2, h3, G2, G3 of the derived equations, from the state's trig."""
    m2, m3, l2, g = p[M2], p[M3], p[L2], p[G]
    r2, r3 = p[R2], p[R3]
    rho = l2 * c2 + r3 * c23
    m11 = (
        p[J_Y1]
        + p[J_X2] * s2 * s2
        + p[J_Y2] * c2 * c2
        + m2 * r2 * r2 * c2 * c2
        + p[J_X3] * s23 * s23
        + p[J_Y3] * c23 * c23
        + m3 * rho * rho
    )
    m22 = p[J_Z2] + p[J_Z3] + m2 * r2 * r2 + m3 * (l2 * l2 + r3 * r3 + 2.0 * l2 * r3 * c3)
    m23 = p[J_Z3] + m3 * (r3 * r3 + l2 * r3 * c3)
    m33 = p[J_Z3] + m3 * r3 * r3
    d121 = (
        s2 * c2 * (p[J_Y2] + m2 * r2 * r2 - p[J_X2])
        + s23 * c23 * (p[J_Y3] - p[J_X3])
        + m3 * rho * (l2 * s2 + r3 * s23)
    )
    d131 = s23 * c23 * (p[J_Y3] - p[J_X3]) + m3 * rho * r3 * s23
    d232 = m3 * l2 * r3 * s3
    h1 = -2.0 * d121 * w1 * w2 - 2.0 * d131 * w1 * w3
    h2 = d121 * w1 * w1 - 2.0 * d232 * w2 * w3 - d232 * w3 * w3
    h3 = d131 * w1 * w1 + d232 * w2 * w2
    g2 = g * (m2 * r2 * c2 + m3 * (l2 * c2 + r3 * c23))
    g3 = g * m3 * r3 * c23
    return m11, m22, m23, m33, h1, h2, h3, g2, g3


@numba.njit(cache=True, inline="always")
def _accel(p, q, w, qc, wc, printed, out):
    m11, m22, m23, m33, h1, h2, h3, g2, g3 = terms_scalar(
        p, q[0], q[1], q[2], w[0], w[1], w[2], printed
    )
    r = p[RELATIVE]
    f1 = p[K1] * (qc[0] - q[0]) + p[C1] * (r * wc[0] - w[0]) - h1
    f2 = p[K2] * (qc[1] - q[1]) + p[C2] * (r * wc[1] - w[1]) - h2 - g2
    f3 = p[K3] * (qc[2] - q[2]) + p[C3] * (r * wc[2] - w[2]) - h3 - g3
    det = m22 * m33 - m23 * m23  # M is block-diagonal: joint 1 alone, joints 2–3 coupled
    out[0] = f1 / m11
    out[1] = (m33 * f2 - m23 * f3) / det
    out[2] = (m22 * f3 - m23 * f2) / det


@numba.njit(cache=True, inline="always")
def record_errors(p, b, k, q1, q2, q3, p_cmd, t_motion, motion, total, norm):
    """P's error at sample k of case b: updates the maxima, returns (Δx, Δy, Δz), finite or not."""
    rho = p[L2] * math.cos(q2) + p[L3] * math.cos(q2 + q3)
    e0 = math.cos(q1) * rho - p_cmd[b, k, 0]
    e1 = math.sin(q1) * rho - p_cmd[b, k, 1]
    e2 = p[L3] * math.sin(q2 + q3) + p[L2] * math.sin(q2) + p[LAM] - p_cmd[b, k, 2]
    if not (math.isfinite(e0) and math.isfinite(e1) and math.isfinite(e2)):
        return e0, e1, e2
    e = (abs(e0), abs(e1), abs(e2))
    if t_motion:
        norm[b] = max(norm[b], math.sqrt(e0 * e0 + e1 * e1 + e2 * e2))
    for i in range(3):
        if t_motion and e[i] > motion[b, i]:
            motion[b, i] = e[i]
        if e[i] > total[b, i]:
            total[b, i] = e[i]
    return e0, e1, e2


@numba.njit(cache=True, parallel=True)
def integrate(
    params,
    q0,
    offsets,
    lengths,
    tables,
    node_steps,
    p_cmd,
    sample_period,
    stride,
    printed,
    motion,
    total,
    final,
    norm,
    diverged,
    record,
    q_samples,
):
    """RK4 over every case (in parallel); fills the error maxima and the divergence times.

    Each case steps interval by interval through its node times, the profile's breakpoints among
    them, with the command's stage values from its step table: no step straddles a point where
    the command jumps or kinks.

    Args:
        params: (B, N_PARAMS) case parameters.
        q0: (B, 3) initial link angles [rad] (at rest).
        offsets: (B + 1,) case b's intervals are rows offsets[b] to offsets[b + 1] of the next
            three (the cases' tables one after another: flat arrays, no typed list to compile).
        lengths: (N,) each interval's length [s].
        tables: (N, 3, 6) each interval's command (θ_cmd, θ̇_cmd) at its start⁺, middle and
            end⁻.
        node_steps: (N,) the uniform step index an interval ends on, or −1.
        p_cmd: (B, nsample, 3) commanded P at the samples [m].
        sample_period: Sample spacing [s].
        stride: Uniform steps per sample.
        printed: Use eqs (1)–(3) as printed instead of the derived equations.
        motion: (B, 3) output, max |Δp| per axis over the motion [m].
        total: (B, 3) output, max |Δp| per axis over motion and tail [m].
        final: (B, 3) output, Δp at the end [m].
        norm: (B,) output, max ‖Δp‖ over the motion [m].
        diverged: (B,) output, time of a non-finite state, or −1 [s].
        record: Also store the link angles at every sample in ``q_samples``.
        q_samples: (B, nsample, 3) output when ``record`` [rad] (else any array, untouched).
    """
    nb = params.shape[0]
    nsample = p_cmd.shape[1]
    for b in numba.prange(nb):
        p = params[b]
        q = q0[b].copy()
        w = np.zeros(3)
        a1, a2, a3, a4 = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
        qs = np.empty(3)
        w2, w3, w4 = np.empty(3), np.empty(3), np.empty(3)
        last = min(nsample - 1, math.floor(p[T_END] / sample_period + 1e-9))
        diverged[b] = -1.0
        k = 0
        lo, hi = offsets[b], offsets[b + 1]
        length, table, node_step = lengths[lo:hi], tables[lo:hi], node_steps[lo:hi]
        end = length.size
        for n in range(end + 1):
            if k >= 0:  # at a sample: record it
                t = k * sample_period
                e0, e1, e2 = record_errors(
                    p, b, k, q[0], q[1], q[2], p_cmd, t <= p[T_MOTION] + 1e-12, motion, total, norm
                )
                if not (math.isfinite(e0) and math.isfinite(e1) and math.isfinite(e2)):
                    diverged[b] = t
                    break
                if record:
                    q_samples[b, k, 0], q_samples[b, k, 1], q_samples[b, k, 2] = q[0], q[1], q[2]
                if k == last:
                    final[b, 0], final[b, 1], final[b, 2] = e0, e1, e2
                    break
            if n == end:
                break
            dt = length[n]
            c = table[n]
            _accel(p, q, w, c[0, 0:3], c[0, 3:6], printed, a1)
            for i in range(3):
                qs[i] = q[i] + 0.5 * dt * w[i]
                w2[i] = w[i] + 0.5 * dt * a1[i]
            _accel(p, qs, w2, c[1, 0:3], c[1, 3:6], printed, a2)
            for i in range(3):
                qs[i] = q[i] + 0.5 * dt * w2[i]
                w3[i] = w[i] + 0.5 * dt * a2[i]
            _accel(p, qs, w3, c[1, 0:3], c[1, 3:6], printed, a3)
            for i in range(3):
                qs[i] = q[i] + dt * w3[i]
                w4[i] = w[i] + dt * a3[i]
            _accel(p, qs, w4, c[2, 0:3], c[2, 3:6], printed, a4)
            for i in range(3):
                q[i] += dt / 6.0 * (w[i] + 2.0 * w2[i] + 2.0 * w3[i] + w4[i])
                w[i] += dt / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i])
            s = node_step[n]
            k = s // stride if s >= 0 and s % stride == 0 else -1

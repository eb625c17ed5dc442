"""Compiled kernel of the batched engine for two-inertia drives: switch-aware RK4, in scalars.

The equations are :mod:`agrosim.physics.two_inertia`'s (12 states: q, θ, q̇, θ̇), the link terms
:mod:`agrosim.engines.kernel`'s ``terms_derived`` (the verified derivation). The clip
τ_m = clip(u, ±τ_max) makes the right-hand side non-smooth where a motor torque reaches its
limit; stepping across such a kink costs RK4 its order (O(h²) instead of O(h⁴)). So the clip is
*frozen* over each step (per joint mode 0: τ_m = u; ±1: τ_m = ±τ_max): after a trial step the
unclipped torques are checked, and if a joint's mode would change, the switch time is found by
the Illinois variant of regula falsi (Dowell & Jarratt, BIT 11, 1971) on
φ(τ) = u_i(t + τ, RK4 sub-step of length τ) ∓ τ_max_i, to |φ| < :data:`SWITCH_TOLERANCE_NM`; the
step is split there and the mode flipped. Every sub-step integrates a smooth right-hand side, so
the scheme keeps RK4's fourth order.

The command inside a step comes from its step table (start⁺, middle, end⁻ of the interval, the
profile's breakpoints being nodes): exact at a whole step's stages, and at a sub-step's stages the
quadratic through those three values (error O(h³) of the command on the few sub-steps at
switches, so the global error stays O(h⁴)). This is the same mechanism that makes the engine
exact at the profile's breakpoints: a step never straddles a point where the right-hand side is
not smooth, known in advance (breakpoints) or located (switches). Whole steps are inlined; the
rare sub-steps are calls, which keeps the compiled kernel small (numba compiles it once, cached).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from agrosim.engines.kernel import record_errors, terms_derived

# Layout of one case's parameter row: the arm's 15 entries of kernel.py first, then the drive.
ARM_PARAMS = 15
B1, K1, CT1, CB1, KP1, KD1, TMAX1 = (ARM_PARAMS + 3 * i for i in range(7))
GAMMA = ARM_PARAMS + 21
T_MOTION = GAMMA + 1
T_END = GAMMA + 2
N_PARAMS = GAMMA + 3
SWITCH_TOLERANCE_NM = 1e-9
"""Accuracy of a located switch, in unclipped torque [N·m]."""
CHATTER = -2.0
"""``diverged`` code of a case whose clip switched more often in one step than allowed."""


@numba.njit(cache=True, inline="always")
def _torque(p, y, c, i):
    """Unclipped motor torque u_i of state y under command row c (θ_cmd, θ̇_cmd, τ_ff)."""
    g = p[GAMMA]
    return (
        p[KP1 + i] * (c[i] - y[3 + i] - g * y[i])
        + p[KD1 + i] * (c[3 + i] - y[9 + i] - g * y[6 + i])
        + c[6 + i]
    )


@numba.njit(cache=True, inline="always")
def _joint(p, y, c, mode, i, out):
    """Joint i's rotor acceleration into ``out``; returns its link-side force τ_s − c_b q̇."""
    ts = p[K1 + i] * (y[3 + i] - y[i]) + p[CT1 + i] * (y[9 + i] - y[6 + i])
    tm = _torque(p, y, c, i) if mode[i] == 0 else mode[i] * p[TMAX1 + i]
    out[9 + i] = (tm - ts) / p[B1 + i]
    out[i] = y[6 + i]
    out[3 + i] = y[9 + i]
    return ts - p[CB1 + i] * y[6 + i]


@numba.njit(cache=True, inline="always")
def _rhs(p, y, c, mode, out):
    """Ẏ of the 12 states with the clip frozen at ``mode`` (3 ints)."""
    s2, c2, s3, c3 = math.sin(y[1]), math.cos(y[1]), math.sin(y[2]), math.cos(y[2])
    s23, c23 = math.sin(y[1] + y[2]), math.cos(y[1] + y[2])
    m11, m22, m23, m33, h1, h2, h3, g2, g3 = terms_derived(
        p, s2, c2, s3, c3, s23, c23, y[6], y[7], y[8]
    )
    f0 = _joint(p, y, c, mode, 0, out) - h1
    f1 = _joint(p, y, c, mode, 1, out) - h2 - g2
    f2 = _joint(p, y, c, mode, 2, out) - h3 - g3
    det = m22 * m33 - m23 * m23  # M is block-diagonal: joint 1 alone, joints 2–3 coupled
    out[6] = f0 / m11
    out[7] = (m33 * f1 - m23 * f2) / det
    out[8] = (m22 * f2 - m23 * f1) / det


@numba.njit(cache=True, inline="always")
def _interp(tab, H, tau, out):
    """The quadratic through the interval's (start, middle, end) command rows at τ ∈ [0, H]."""
    s = tau / H if H > 0 else 0.0
    l0 = (2.0 * s - 1.0) * (s - 1.0)
    lm = 4.0 * s * (1.0 - s)
    l1 = s * (2.0 * s - 1.0)
    for j in range(9):
        out[j] = l0 * tab[0, j] + lm * tab[1, j] + l1 * tab[2, j]


@numba.njit(cache=True)
def _rhs_call(p, y, c, mode, out):
    """:func:`_rhs` as a call, for the rare sub-steps at switches (keeps the kernel small)."""
    _rhs(p, y, c, mode, out)


@numba.njit(cache=True)
def _rk4(p, y, tab, H, ta, tb, mode, out, work):
    """One RK4 sub-step from τ_a to τ_b inside an interval of length H, clip frozen.

    For the clip's switches only (the switch search and the split steps); the whole steps of
    the main loop are :func:`_rk4_whole`, inlined. The command at the sub-step's stages is the
    quadratic through the interval's three table rows.
    """
    k1, k2, k3, k4, ys = work[0], work[1], work[2], work[3], work[4]
    c0, cm, c1 = work[5, :9], work[6, :9], work[7, :9]
    _interp(tab, H, ta, c0)
    _interp(tab, H, 0.5 * (ta + tb), cm)
    _interp(tab, H, tb, c1)
    h = tb - ta
    _rhs_call(p, y, c0, mode, k1)
    for j in range(12):
        ys[j] = y[j] + 0.5 * h * k1[j]
    _rhs_call(p, ys, cm, mode, k2)
    for j in range(12):
        ys[j] = y[j] + 0.5 * h * k2[j]
    _rhs_call(p, ys, cm, mode, k3)
    for j in range(12):
        ys[j] = y[j] + h * k3[j]
    _rhs_call(p, ys, c1, mode, k4)
    for j in range(12):
        out[j] = y[j] + h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@numba.njit(cache=True, inline="always")
def _rk4_whole(p, y, tab, H, mode, out, k1, k2, k3, k4, ys):
    """One whole step over an interval with the table's own stage values (the common case)."""
    c0, cm, c1 = tab[0], tab[1], tab[2]
    _rhs(p, y, c0, mode, k1)
    for j in range(12):
        ys[j] = y[j] + 0.5 * H * k1[j]
    _rhs(p, ys, cm, mode, k2)
    for j in range(12):
        ys[j] = y[j] + 0.5 * H * k2[j]
    _rhs(p, ys, cm, mode, k3)
    for j in range(12):
        ys[j] = y[j] + H * k3[j]
    _rhs(p, ys, c1, mode, k4)
    for j in range(12):
        out[j] = y[j] + H / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@numba.njit(cache=True, inline="always")
def _mode_after(p, mode, u, i):
    """The mode joint i takes for torque u, given its current mode (at the bound: kept)."""
    tmax = p[TMAX1 + i]
    if mode[i] == 0:
        if u > tmax:
            return 1
        if u < -tmax:
            return -1
        return 0
    if mode[i] == 1:
        return 0 if u < tmax else 1
    return 0 if u > -tmax else -1


@numba.njit(cache=True)
def _switch_time(p, y, tab, H, ta, tb, mode, i, bound, work, trial):
    """Root τ* ∈ (τ_a, τ_b] of u_i(τ, RK4(y, τ_a → τ)) − bound by the Illinois method."""
    cbuf = work[8, :9]
    _interp(tab, H, ta, cbuf)
    fa = _torque(p, y, cbuf, i) - bound
    a, b = ta, tb
    _rk4(p, y, tab, H, ta, tb, mode, trial, work)
    _interp(tab, H, tb, cbuf)
    fb = _torque(p, trial, cbuf, i) - bound
    if fa == 0.0 or fa * fb > 0.0:
        return ta if fa == 0.0 else tb
    side = 0
    c = b
    for _ in range(100):
        c = b - fb * (b - a) / (fb - fa)
        _rk4(p, y, tab, H, ta, c, mode, trial, work)
        _interp(tab, H, c, cbuf)
        fc = _torque(p, trial, cbuf, i) - bound
        if abs(fc) < SWITCH_TOLERANCE_NM or abs(b - a) < 1e-15:
            break
        if fc * fb > 0.0:
            b, fb = c, fc
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a, fa = c, fc
            if side == 1:
                fb *= 0.5
            side = 1
    return c


@numba.njit(cache=True, parallel=True)
def integrate(
    params,
    y0,
    offsets,
    starts,
    lengths,
    tables,
    node_steps,
    p_cmd,
    sample_period,
    stride,
    max_substeps,
    motion,
    total,
    final,
    norm,
    diverged,
    peak_torque,
    saturated,
    peak_speed,
    switches,
    record,
    y_samples,
    u_samples,
):
    """Switch-aware RK4 over every case (in parallel); fills the maxima and the drive report.

    Args:
        params: (B, N_PARAMS) case parameters.
        y0: (B, 12) rest states (q, θ, q̇, θ̇).
        offsets: (B + 1,) case b's intervals are rows offsets[b] to offsets[b + 1] of the next
            four (the cases' tables one after another: flat arrays, no typed list to compile).
        starts: (N,) each interval's start time [s].
        lengths: (N,) each interval's length [s].
        tables: (N, 3, 9) each interval's (θ_cmd, θ̇_cmd, τ_ff) at its start⁺, middle and end⁻.
        node_steps: (N,) the uniform step index an interval ends on, or −1.
        p_cmd: (B, nsample, 3) commanded P at the samples [m].
        sample_period: Sample spacing [s].
        stride: Uniform steps per sample.
        max_substeps: Most sub-steps per interval (more: chattering, ``diverged`` = CHATTER).
        motion: (B, 3) output, max |Δp| per axis over the motion [m].
        total: (B, 3) output, max |Δp| per axis over motion and tail [m].
        final: (B, 3) output, Δp at the end [m].
        norm: (B,) output, max ‖Δp‖ over the motion [m].
        diverged: (B,) output, time of a non-finite state, CHATTER, or −1 [s].
        peak_torque: (B, 3) output, max |τ_m| at the samples within 0 ≤ t ≤ T [N·m].
        saturated: (B, 3) output, clipped time within 0 ≤ t ≤ T [s] (exact: located switches).
        peak_speed: (B, 3) output, max |θ̇| at the samples within 0 ≤ t ≤ T [rad/s].
        switches: (B,) output, clip switches located.
        record: Also store y and u at every sample.
        y_samples: (B, nsample, 12) output when ``record``.
        u_samples: (B, nsample, 3) output when ``record`` [N·m].
    """
    nb = params.shape[0]
    nsample = p_cmd.shape[1]
    for b in numba.prange(nb):
        p = params[b]
        y = y0[b].copy()
        trial = np.empty(12)
        work = np.empty((9, 12))
        k1, k2, k3, k4, ys = np.empty(12), np.empty(12), np.empty(12), np.empty(12), np.empty(12)
        mode = np.zeros(3, dtype=np.int64)
        new = np.zeros(3, dtype=np.int64)
        last = min(nsample - 1, math.floor(p[T_END] / sample_period + 1e-9))
        diverged[b] = -1.0
        switches[b] = 0
        lo, hi = offsets[b], offsets[b + 1]
        start, length, table = starts[lo:hi], lengths[lo:hi], tables[lo:hi]
        node_step = node_steps[lo:hi]
        first, end = 0, length.size
        for i in range(3):
            mode[i] = _mode_after(p, mode, _torque(p, y, table[first, 0], i), i)
        k = 0
        for n in range(first, end + 1):
            if k >= 0:
                t = k * sample_period
                in_motion = t <= p[T_MOTION] + 1e-12
                e0, e1, e2 = record_errors(
                    p, b, k, y[0], y[1], y[2], p_cmd, in_motion, motion, total, norm
                )
                if not (math.isfinite(e0) and math.isfinite(e1) and math.isfinite(e2)):
                    diverged[b] = t
                    break
                row = table[first, 0] if n == first else table[n - 1, 2]
                for i in range(3):
                    u = _torque(p, y, row, i)
                    if record:
                        u_samples[b, k, i] = u
                    if in_motion:
                        peak_torque[b, i] = max(peak_torque[b, i], min(abs(u), p[TMAX1 + i]))
                        peak_speed[b, i] = max(peak_speed[b, i], abs(y[9 + i]))
                if record:
                    for j in range(12):
                        y_samples[b, k, j] = y[j]
                if k == last:
                    final[b, 0], final[b, 1], final[b, 2] = e0, e1, e2
                    break
            if n == end:
                break
            t0 = start[n]
            H = length[n]
            tab = table[n]
            jumped = n == first
            if not jumped:  # a jump of the command at a breakpoint may switch the clip
                for j in range(9):
                    if tab[0, j] != table[n - 1, 2, j]:
                        jumped = True
                        break
            if H > 0.0 and jumped:
                for i in range(3):
                    m = _mode_after(p, mode, _torque(p, y, tab[0], i), i)
                    if m != mode[i]:
                        mode[i] = m
                        switches[b] += 1
            ta = 0.0
            nsub = 0
            while ta < H:
                nsub += 1
                if nsub > max_substeps:
                    diverged[b] = CHATTER
                    break
                if ta == 0.0:
                    _rk4_whole(p, y, tab, H, mode, trial, k1, k2, k3, k4, ys)
                else:
                    _rk4(p, y, tab, H, ta, H, mode, trial, work)
                changed = False
                for i in range(3):
                    new[i] = _mode_after(p, mode, _torque(p, trial, tab[2], i), i)
                    if new[i] != mode[i]:
                        changed = True
                tb = H
                joint = -1
                if changed:
                    for i in range(3):
                        if new[i] == mode[i]:
                            continue
                        bound = p[TMAX1 + i] * (new[i] if mode[i] == 0 else mode[i])
                        ts = _switch_time(p, y, tab, H, ta, H, mode, i, bound, work, trial)
                        if ts < tb or joint < 0:
                            tb, joint = ts, i
                    if tb < H:
                        _rk4(p, y, tab, H, ta, tb, mode, trial, work)
                    else:
                        _rk4(p, y, tab, H, ta, H, mode, trial, work)
                lo = max(t0 + ta, 0.0)
                hi = min(t0 + tb, p[T_MOTION])
                if hi > lo:
                    for i in range(3):
                        if mode[i] != 0:
                            saturated[b, i] += hi - lo
                for j in range(12):
                    y[j] = trial[j]
                if changed:
                    if tb < H:
                        mode[joint] = new[joint]
                        switches[b] += 1
                    else:  # every change happens at the step's end
                        for i in range(3):
                            if new[i] != mode[i]:
                                mode[i] = new[i]
                                switches[b] += 1
                ta = tb
            if diverged[b] == CHATTER:
                break
            s = node_step[n]
            k = s // stride if s >= 0 and s % stride == 0 else -1

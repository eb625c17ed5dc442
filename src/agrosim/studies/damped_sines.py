"""Damped-sinusoid fit: x(t) ≈ c0 + Σ_m A_m e^{−σ_m τ} cos(ω_m τ + φ_m), τ = t − t0.

One or more channels (columns of ``x``) share the poles s_m = −σ_m ± iω_m and have their own
offsets, amplitudes and phases — the free response of a linear system seen by several sensors.

1. **Initial poles** by the matrix pencil method (Hua & Sarkar, "Matrix pencil method for
   estimating parameters of exponentially damped/undamped sinusoids in noise", IEEE Trans.
   ASSP 38(5), 1990; the SVD-filtered form of Sarkar & Pereira, IEEE Antennas Propag. Mag. 37(1),
   1995): the channels' Hankel matrices, stacked, share a row space spanned by (1, z, …, z^L)
   for every discrete pole z = e^{s Δt}; its M dominant right singular vectors V satisfy
   V[:, 1:] = Φ V[:, :-1] with eig(Φ) = z. The pencil is run with a few more poles than asked
   for and the modes with the most energy in the window are kept; or the poles are seeded
   (e.g. by the linearised modes of :mod:`agrosim.physics.modes`).
2. **Refinement** by nonlinear least squares on the poles only, the linear parameters
   (offsets, a_m, b_m of a cos ωτ + b sin ωτ) eliminated by linear least squares at every
   evaluation — variable projection (Golub & Pereyra, SIAM J. Numer. Anal. 10(2), 1973) —
   with ``scipy.optimize.least_squares``.
3. **Uncertainty**: the Gauss–Newton covariance s²(JᵀJ)⁻¹ of the full model (poles and linear
   parameters) at the optimum, s² = RSS / (N − p) (e.g. Seber & Wild, *Nonlinear Regression*,
   §2.1), propagated to f and ζ to first order.

For each mode: damped frequency f = ω/2π [Hz], decay σ [1/s], ζ = σ/√(σ² + ω²), natural
frequency √(σ² + ω²)/2π, amplitude A = √(a² + b²) and phase φ = atan2(−b, a) per channel at τ = 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

Array = NDArray[np.float64]

PENCIL_SAMPLES = 250
"""Samples per channel the matrix pencil starts from at most: longer records are decimated for
the start (the refinement uses every sample). The pencil's SVD grows as the square of the
record; 250 samples keep a 17.6 Hz mode at ≥ 28 samples per period."""


@dataclass(frozen=True)
class FittedMode:
    """One damped sinusoid of a fit, shared by all channels."""

    frequency_hz: float
    """Damped frequency f = ω/2π [Hz]."""
    decay_per_s: float
    """Decay rate σ [1/s] (the envelope is e^{−σ τ})."""
    amplitude: Array
    """Amplitude A per channel at τ = 0 (k,) [units of x]."""
    phase_rad: Array
    """Phase φ per channel (k,) [rad], A cos(ωτ + φ)."""
    frequency_std_hz: float = float("nan")
    """Standard error of f [Hz] (Gauss–Newton covariance)."""
    decay_std_per_s: float = float("nan")
    """Standard error of σ [1/s]."""

    @property
    def omega_rad_s(self) -> float:
        """Damped angular frequency ω [rad/s]."""
        return 2 * np.pi * self.frequency_hz

    @property
    def zeta(self) -> float:
        """Damping ratio ζ = σ / √(σ² + ω²) [1] (λ = −σ ± iω = −ζω_n ± iω_n√(1 − ζ²))."""
        return float(self.decay_per_s / np.hypot(self.decay_per_s, self.omega_rad_s))

    @property
    def natural_frequency_hz(self) -> float:
        """Undamped natural frequency f_n = √(σ² + ω²) / 2π [Hz]."""
        return float(np.hypot(self.decay_per_s, self.omega_rad_s) / (2 * np.pi))

    @property
    def zeta_std(self) -> float:
        """Standard error of ζ [1], first-order propagation of σ's and ω's (correlation ignored)."""
        s, w = self.decay_per_s, self.omega_rad_s
        r3 = np.hypot(s, w) ** 3
        ds, dw = w * w / r3, -s * w / r3  # ∂ζ/∂σ, ∂ζ/∂ω
        return float(np.hypot(ds * self.decay_std_per_s, dw * 2 * np.pi * self.frequency_std_hz))

    @property
    def amplitude_norm(self) -> float:
        """Euclidean norm of the per-channel amplitudes at τ = 0 [units of x]."""
        return float(np.linalg.norm(self.amplitude))

    def amplitude_norm_at(self, tau_s: float) -> float:
        """‖A‖ e^{−σ τ}: the mode's amplitude norm at τ [s] after t0."""
        return self.amplitude_norm * float(np.exp(-self.decay_per_s * tau_s))


@dataclass(frozen=True)
class DampedSineFit:
    """Result of :func:`fit_damped_sines`."""

    t0_s: float
    """Time origin of the amplitudes and phases [s]."""
    offset: Array
    """c0 per channel (k,) [units of x] (zeros if no offset was fitted)."""
    modes: tuple[FittedMode, ...]
    """The fitted modes, sorted by frequency."""
    residual_rms: Array
    """RMS of x − fit per channel (k,) [units of x]."""
    relative_residual: float
    """‖x − fit‖ / ‖x − mean(x)‖ over all channels [1]."""
    initial_poles: tuple[complex, ...]
    """The poles −σ + iω [1/s] the refinement started from."""
    success: bool
    """The least-squares solver reported convergence."""

    def evaluate(self, t: ArrayLike) -> Array:
        """The fitted model at times ``t`` (n,) [s], shape (n, k)."""
        tau = np.asarray(t, dtype=float) - self.t0_s
        out = np.broadcast_to(self.offset, (*tau.shape, self.offset.size)).copy()
        for m in self.modes:
            env = np.exp(-m.decay_per_s * tau)[..., None]
            out += m.amplitude * env * np.cos(m.omega_rad_s * tau[..., None] + m.phase_rad)
        return out


def _as_channels(x: ArrayLike) -> tuple[Array, bool]:
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        return x[:, None], True
    if x.ndim != 2:
        raise ValueError(f"x must be (n,) or (n, k); got shape {x.shape}")
    return x, False


def matrix_pencil_poles(
    x: ArrayLike, dt_s: float, order: int, pencil: int | None = None
) -> NDArray[np.complex128]:
    """Continuous-time poles s = log(z)/Δt [1/s] of a sum of ``order`` damped exponentials.

    SVD-filtered matrix pencil (Hua & Sarkar 1990; Sarkar & Pereira 1995), channels sharing the
    poles: the Hankel matrices Y_c[i, j] = x_c[i + j], i < n − L, j ≤ L, are stacked, the
    ``order`` dominant right singular vectors V (rows) give Φ = V[:, 1:] V[:, :-1]⁺ and z = eig(Φ).

    Args:
        x: Uniformly sampled signal (n,) or (n, k).
        dt_s: Sample spacing Δt [s].
        order: Number of complex exponentials M (a real cosine needs 2, an offset 1).
        pencil: Pencil parameter L; default n // 3 (Hua & Sarkar recommend n/3 … n/2 in noise).

    Returns:
        The M poles (complex; conjugate pairs for real signals).
    """
    X, _ = _as_channels(x)
    n = X.shape[0]
    L = n // 3 if pencil is None else int(pencil)
    if not (order <= L <= n - order):
        raise ValueError(f"need order ≤ L ≤ n − order; got order={order}, L={L}, n={n}")
    rows = n - L
    idx = np.arange(rows)[:, None] + np.arange(L + 1)[None, :]
    Y = np.vstack([X[idx, c] for c in range(X.shape[1])])
    # Y = QR has Y's right singular vectors in R's: the SVD of the small square R costs a
    # fraction of Y's (and stays clear of a multithreaded BLAS's start-up on a tall matrix)
    _, _, Vh = np.linalg.svd(np.linalg.qr(Y, mode="r"), full_matrices=False)
    V = Vh[:order]
    Phi = V[:, 1:] @ np.linalg.pinv(V[:, :-1])
    z = np.linalg.eigvals(Phi).astype(complex)
    return np.log(z) / dt_s


def basis(tau: Array, poles: Array, offset: bool) -> Array:
    """Columns 1 (if offset), e^{−στ}cos ωτ, e^{−στ}sin ωτ per mode; poles as (σ, ω) rows."""
    cols = [np.ones_like(tau)] if offset else []
    for sigma, omega in poles:
        env = np.exp(-sigma * tau)
        cols += [env * np.cos(omega * tau), env * np.sin(omega * tau)]
    return np.stack(cols, axis=1)


def _select(
    tau: Array, X: Array, s: NDArray[np.complex128], n_modes: int, offset: bool
) -> list[complex]:
    """The n_modes oscillating poles (Im s > 0) with the most energy in the window."""
    span = float(tau.max() - tau.min())
    dt = span / max(tau.size - 1, 1)
    # oscillating, finite, not growing by more than e^5 over the window and not decaying by more
    # than e per sample (the surplus order's spurious poles; they would wreck the solve below)
    cand = [
        p
        for p in s
        if np.isfinite(p) and p.imag > 1e-9 * abs(p) and p.real * span < 5 and -p.real * dt < 1
    ]
    if len(cand) < n_modes:
        raise ValueError(
            f"the pencil found {len(cand)} oscillating pole(s), fewer than the {n_modes} asked for"
        )
    poles = np.array([(-p.real, p.imag) for p in cand])
    Phi = basis(tau, poles, offset)
    coef, *_ = np.linalg.lstsq(Phi, X, rcond=None)
    j0 = 1 if offset else 0
    energy = [
        float(
            np.sum((Phi[:, j0 + 2 * i : j0 + 2 * i + 2] @ coef[j0 + 2 * i : j0 + 2 * i + 2]) ** 2)
        )
        for i in range(len(cand))
    ]
    keep = np.argsort(energy)[::-1][:n_modes]
    return [cand[i] for i in keep]


def fit_damped_sines(
    t: ArrayLike,
    x: ArrayLike,
    n_modes: int,
    offset: bool = True,
    seed: Sequence[tuple[float, float]] | None = None,
    extra_order: int = 2,
    t0_s: float | None = None,
) -> DampedSineFit:
    """Fit x(t) ≈ c0 + Σ_m A_m e^{−σ_m τ} cos(ω_m τ + φ_m), poles shared by the channels.

    Args:
        t: Uniform sample times (n,) [s].
        x: Samples (n,) or (n, k); each column a channel with its own c0, A_m, φ_m.
        n_modes: Number of damped sinusoids, 1 to 3.
        offset: Fit a constant c0 per channel.
        seed: Initial (f [Hz], σ [1/s]) per mode instead of the matrix pencil.
        extra_order: Surplus poles for the pencil (absorbs unmodelled modes and noise).
        t0_s: Time origin τ = 0 of amplitudes and phases [s]; default t[0].

    Returns:
        The fit (modes sorted by frequency), its residual and convergence flag.

    Raises:
        ValueError: bad shapes, non-uniform sampling, ``n_modes`` outside 1…3, or too few
            oscillating poles found.
    """
    if not 1 <= n_modes <= 3:
        raise ValueError(f"n_modes must be 1, 2 or 3; got {n_modes}")
    t = np.asarray(t, dtype=float)
    X, _ = _as_channels(x)
    if t.ndim != 1 or t.size != X.shape[0] or t.size < 4 * (2 * n_modes + 1):
        raise ValueError(f"t must be (n,) matching x, with n ≥ {4 * (2 * n_modes + 1)} samples")
    dt = float(np.mean(np.diff(t)))
    if not np.allclose(np.diff(t), dt, rtol=1e-6, atol=0):
        raise ValueError("samples must be uniformly spaced")
    t0 = float(t[0]) if t0_s is None else float(t0_s)
    tau = t - t[0]  # fit on τ ≥ 0 (no overflow of fast envelopes); moved to t0 at the end
    shift = t0 - float(t[0])
    if seed is None:
        order = 2 * n_modes + (1 if offset else 0) + max(0, int(extra_order))
        step = max(1, t.size // PENCIL_SAMPLES)  # the start only: every step-th sample
        s = matrix_pencil_poles(X[::step], dt * step, order)
        start = _select(tau, X, s, n_modes, offset)
    else:
        if len(seed) != n_modes:
            raise ValueError(f"seed has {len(seed)} modes; n_modes is {n_modes}")
        start = [complex(-sig, 2 * np.pi * f) for f, sig in seed]
    theta0 = np.array([[-p.real, p.imag] for p in start]).ravel()
    scale = np.maximum(np.abs(theta0), 1.0)

    def project(theta: Array) -> tuple[Array, Array, Array]:
        Phi = basis(tau, theta.reshape(-1, 2), offset)
        coef = np.asarray(np.linalg.lstsq(Phi, X, rcond=None)[0], dtype=float)
        return Phi, coef, X - Phi @ coef

    sol = least_squares(
        lambda u: project(u * scale)[2].ravel(),
        theta0 / scale,
        method="lm",
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
        max_nfev=2000,
    )
    theta = sol.x * scale
    _, coef, r = project(theta)
    poles = theta.reshape(-1, 2)
    std = _pole_std(tau, poles, coef, r, offset)
    j0 = 1 if offset else 0
    modes = []
    for i, (sigma, omega) in enumerate(poles):
        a, b = coef[j0 + 2 * i], coef[j0 + 2 * i + 1]
        if omega < 0:  # the same real signal with ω → −ω, b → −b
            omega, b = -omega, -b
        # A e^{−σ(τ' + shift)} cos(ω(τ' + shift) + φ') at τ' = t − t0: move the origin to t0
        amp = np.hypot(a, b) * np.exp(-sigma * shift)
        phase = np.angle(np.exp(1j * (np.arctan2(-b, a) + omega * shift)))
        modes.append(
            FittedMode(
                float(omega / (2 * np.pi)),
                float(sigma),
                amp,
                phase,
                float(std[i, 1] / (2 * np.pi)),
                float(std[i, 0]),
            )
        )
    modes.sort(key=lambda m: m.frequency_hz)
    spread = np.linalg.norm(X - X.mean(axis=0))
    return DampedSineFit(
        t0_s=t0,
        offset=coef[0].copy() if offset else np.zeros(X.shape[1]),
        modes=tuple(modes),
        residual_rms=np.sqrt(np.mean(r**2, axis=0)),
        relative_residual=float(np.linalg.norm(r) / spread) if spread > 0 else float("nan"),
        initial_poles=tuple(start),
        success=bool(sol.success),
    )


def _pole_std(tau: Array, poles: Array, coef: Array, r: Array, offset: bool) -> Array:
    """Standard errors (σ, ω) per mode from the full model's Gauss–Newton covariance."""
    n, k = r.shape
    Phi = basis(tau, poles, offset)
    nlin = Phi.shape[1]
    j0 = 1 if offset else 0
    p = 2 * len(poles) + k * nlin
    J = np.zeros((n * k, p))
    for c in range(k):
        rows = slice(c * n, (c + 1) * n)
        for i, (sigma, omega) in enumerate(poles):
            a, b = coef[j0 + 2 * i, c], coef[j0 + 2 * i + 1, c]
            env = np.exp(-sigma * tau)
            cos, sin = np.cos(omega * tau), np.sin(omega * tau)
            J[rows, 2 * i] = -tau * env * (a * cos + b * sin)  # ∂model/∂σ
            J[rows, 2 * i + 1] = tau * env * (-a * sin + b * cos)  # ∂model/∂ω
        J[rows, 2 * len(poles) + c * nlin : 2 * len(poles) + (c + 1) * nlin] = Phi
    dof = n * k - p
    if dof <= 0:
        return np.full(poles.shape, np.nan)
    s2 = float(np.sum(r**2)) / dof
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return np.full(poles.shape, np.nan)
    return np.sqrt(np.abs(np.diag(cov)[: 2 * len(poles)])).reshape(-1, 2)

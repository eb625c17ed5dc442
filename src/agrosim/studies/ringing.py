"""The arm's ring after a motion, measured by fitting damped sinusoids to its error.

After the motion ends the command is held, so the error's tail is the arm's free response about
its rest pose: the static sag plus its modes. :func:`fit_ring` fits them (frequency, decay,
damping ratio, amplitude per axis; :mod:`agrosim.studies.damped_sines`) with a model-free start;
:func:`project_ring` measures a run's ring on poles fitted once (the shaping study's residual
vibration). Why a fit and not zero crossings: subtracting a window's mean from a decaying signal
and timing its crossings biases the frequency (9.02 Hz instead of 8.58 Hz on variant III), and
one mode fitted where two ring biases ζ (tests/test_ringing.py).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim.choices import RING_MODES
from agrosim.engines.base import SimulationResult
from agrosim.model import ArmParameters
from agrosim.physics.modes import Mode, paper_drive_modes, underdamped
from agrosim.studies.damped_sines import DampedSineFit, FittedMode, basis, fit_damped_sines

Array = NDArray[np.float64]


def tail(result: SimulationResult) -> tuple[Array, Array]:
    """(t (n,) [s], Δp (n, 3) [m]) of a run from the end of its motion (samples t ≥ T) on."""
    sel = result.t >= result.duration_s - 1e-12
    return result.t[sel], result.error[sel]


def fit_ring(
    result: SimulationResult,
    n_modes: int = RING_MODES,
    seed: Sequence[tuple[float, float]] | None = None,
) -> DampedSineFit:
    """Damped sinusoids fitted to Δp (x, y, z, poles shared) after the run's motion ends.

    After T the command is held, so the tail is the arm's free response about its rest pose:
    the static sag (the offset c0) plus its modes. Amplitudes and phases refer to t0 = T.

    Args:
        result: A run (any engine) with a tail.
        n_modes: Damped sinusoids to fit (the arm has three modes).
        seed: Initial (f [Hz], σ [1/s]) per mode; default the matrix pencil's (model-free).
    """
    t, e = tail(result)
    return fit_damped_sines(t, e, n_modes, seed=seed, t0_s=result.duration_s)


def dominant(fit: DampedSineFit) -> FittedMode:
    """The fitted mode with the largest amplitude (norm over the channels) at t0."""
    return max(fit.modes, key=lambda m: m.amplitude_norm)


def project_ring(
    result: SimulationResult, poles: Sequence[tuple[float, float]]
) -> tuple[Array, Array, float]:
    """A run's ring after its motion, measured on given poles: amplitude per mode, offset, ring.

    The tail Δp(t), t ≥ T, is least-squares projected on c0 + Σ_m e^{−σ_m τ}(a_m cos ω_m τ +
    b_m sin ω_m τ), τ = t − T, with the poles (f_m [Hz], σ_m [1/s]) fixed — the linear half of
    :func:`fit_damped_sines`, exact for a free response of the poles' linear system. Each mode's
    amplitude is ‖(a_m, b_m)‖ over the three axes at the end of the run's own motion, so that two
    runs of different durations compare like Singer & Seering's V.

    Returns:
        (amplitude per mode (m,) [m], offset c0 (3,) [m], the model-free ring
        max_t≥T ‖Δp(t) − c0‖ [m]).
    """
    t, e = tail(result)
    tau = t - result.duration_s
    sigma_omega = np.array([(s, 2 * np.pi * f) for f, s in poles])
    Phi = basis(tau, sigma_omega, offset=True)
    coef = np.asarray(np.linalg.lstsq(Phi, e, rcond=None)[0], dtype=float)
    amps = np.array(
        [float(np.linalg.norm(coef[1 + 2 * i : 3 + 2 * i])) for i in range(len(sigma_omega))]
    )
    ring = float(np.max(np.linalg.norm(e - coef[0], axis=1)))
    return amps, coef[0].copy(), ring


def ring_summary(fit: DampedSineFit) -> list[dict[str, Any]]:
    """The fitted modes as JSON-ready rows: f, σ, ζ, f_n, amplitude per axis and its norm."""
    return [
        {
            "frequency_hz": m.frequency_hz,
            "decay_per_s": m.decay_per_s,
            "damping_ratio": m.zeta,
            "natural_frequency_hz": m.natural_frequency_hz,
            "amplitude_m": m.amplitude.tolist(),
            "amplitude_norm_m": m.amplitude_norm,
        }
        for m in fit.modes
    ]


@dataclass(frozen=True)
class Ring:
    """The ring after a run's motion, fitted, beside the arm's linearised modes at rest there."""

    fit: DampedSineFit
    """The damped sinusoids fitted to Δp (x, y, z) after the motion (:func:`fit_ring`)."""
    linear: tuple[Mode, ...]
    """The linearised modes at rest with the run's last command held (oscillating ones)."""

    @property
    def by_amplitude(self) -> list[FittedMode]:
        """The fitted modes, largest amplitude (norm over x, y, z at the end of motion) first."""
        return sorted(self.fit.modes, key=lambda m: -m.amplitude_norm)

    def nearest_linear(self, fitted: FittedMode) -> Mode:
        """The linearised mode whose damped frequency is nearest the fitted one's."""
        return min(self.linear, key=lambda m: abs(m.f_d_hz - fitted.frequency_hz))


def ring_after_motion(
    result: SimulationResult,
    arm: ArmParameters,
    stiffness: ArrayLike,
    damping: ArrayLike,
    n_modes: int = RING_MODES,
) -> Ring:
    """Fit the ring after ``result``'s motion and linearise the arm where it rings.

    The fit starts model-free (matrix pencil); should the pencil find too few oscillating poles
    (a faint ring), it starts from the linearised modes instead.

    Args:
        result: The run.
        arm: The simulated arm (the plant).
        stiffness: The drive stiffness the run simulated, per joint [N·m/rad].
        damping: Its damping, per joint [N·m·s/rad].
        n_modes: Damped sinusoids to fit.
    """
    linear = underdamped(paper_drive_modes(arm, result.q_cmd[-1], stiffness, damping))
    try:
        fit = fit_ring(result, n_modes)
    except ValueError:
        fit = fit_ring(result, n_modes, seed=[(m.f_d_hz, m.decay_per_s) for m in linear[:n_modes]])
    return Ring(fit, linear)

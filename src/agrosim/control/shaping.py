"""Input shapers (ZV, ZVD, EI, two-mode), their residual vibration, and shaping a reference.

An input shaper is a train of impulses A_i δ(t − t_i), Σ A_i = 1, convolved with a command. For
a mode of natural frequency ω and damping ratio ζ (ω_d = ω√(1 − ζ²)) the vibration left after
the last impulse, relative to that of a single unit impulse, is (Singer & Seering, "Preshaping
command inputs to reduce system vibration", J. Dyn. Sys. Meas. Control 112(1), 1990, eqs 4–6)

    V(ω, ζ) = e^{−ζω t_N} √(C² + S²),
    C = Σ A_i e^{ζω t_i} cos(ω_d t_i),   S = Σ A_i e^{ζω t_i} sin(ω_d t_i).

The shapers (T_d = 2π/ω_d the damped period, K = exp(−ζπ/√(1 − ζ²))):

* ZV (Singer & Seering 1990): A = [1, K]/(1 + K), t = [0, T_d/2]; V = 0 at the design mode.
* ZVD (Singer & Seering 1990): A = [1, 2K, K²]/(1 + K)², t = [0, T_d/2, T_d]; V = ∂V/∂ω = 0.
* EI, extra-insensitive (Singhose, Seering & Singer, "Residual vibration reduction using vector
  diagrams to generate shaped inputs", J. Mech. Des. 116(2), 1994; Singhose, Derezinski &
  Singer, J. Guid. Control Dyn. 19(2), 1996): three impulses that hold V to V_tol (not 0) at the
  design frequency so that it vanishes at two frequencies on either side. Undamped closed form
  A = [(1 + V)/4, (1 − V)/2, (1 + V)/4], t = [0, T/2, T]. For ζ > 0 it is solved
  (:func:`ei_shaper`) from its defining constraints, 7 equations in A1, A2, A3, t2, t3 and the
  two zero-vibration frequencies ω_lo < ω < ω_hi: Σ A_i = 1; V(ω) = V_tol; ∂V/∂ω(ω) = 0;
  C = S = 0 at ω_lo and at ω_hi.
* Two modes (``zv2``, ``zvd2``): the convolution of one shaper per mode (Singer & Seering 1990);
  its V at each mode is that factor's V times the other factor's, so at most the factor's.

Where along a path the impulses are designed, and how a reference is shaped:
:mod:`agrosim.control.schedule`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from agrosim.choices import EI_VTOL, SHAPER, ShaperName
from agrosim.errors import ScenarioError
from agrosim.physics.modes import Mode, underdamped
from agrosim.scenario.path import BREAKPOINT_MERGE_S

Array = NDArray[np.float64]

DESIGNS: dict[str, tuple[str, int]] = {
    "zv": ("zv", 1),
    "zvd": ("zvd", 1),
    "ei": ("ei", 1),
    "zv2": ("zv", 2),
    "zvd2": ("zvd", 2),
}
"""Shaper name (:data:`agrosim.choices.SHAPER`) → (single-mode design, modes shaped, lowest
first)."""
EI_RESIDUAL_MAX = 1e-10
"""Largest residual of the seven EI constraints accepted (units ω = 1)."""
EI_MAX_ZETA = 0.5
"""Largest damping ratio an EI shaper is designed for [1]. Continued in ζ from the undamped
closed form, the solution family is smooth up to ζ ≈ 0.55 (its constraints met to 1e-14) and
then degenerates (ω_hi runs away, A3 → 0); Singhose et al. tabulate EI for ζ ≤ 0.3."""


@dataclass(frozen=True)
class Shaper:
    """A train of impulses A_i at times t_i (t_1 = 0, ascending, A_i > 0, Σ A_i = 1)."""

    amplitudes: tuple[float, ...]
    """A_i [1]."""
    times_s: tuple[float, ...]
    """t_i [s]."""
    name: str = "shaper"
    """Label for tables (``ZV``, ``ZVD``, ``EI``, ``ZV×ZV`` …)."""

    def __post_init__(self) -> None:
        a, t = np.asarray(self.amplitudes, float), np.asarray(self.times_s, float)
        if a.ndim != 1 or a.shape != t.shape or a.size == 0:
            raise ScenarioError("a shaper needs as many impulse times as amplitudes (at least one)")
        if not (np.isfinite(a).all() and np.isfinite(t).all()) or np.any(a <= 0):
            raise ScenarioError(f"a shaper's amplitudes {a.tolist()} must be finite and > 0")
        if t[0] != 0.0 or np.any(np.diff(t) <= 0):
            raise ScenarioError(f"a shaper's times {t.tolist()} s must start at 0 and increase")
        if abs(float(a.sum()) - 1.0) > 1e-9:
            raise ScenarioError(f"a shaper's amplitudes must sum to 1; they sum to {a.sum()!r}")
        object.__setattr__(self, "amplitudes", tuple(float(x) for x in a))
        object.__setattr__(self, "times_s", tuple(float(x) for x in t))

    @property
    def delay_s(self) -> float:
        """The time the shaper adds to a motion, t_N [s]."""
        return self.times_s[-1]

    def convolve(self, other: Shaper, name: str | None = None) -> Shaper:
        """The shaper whose impulse train is this one's convolved with ``other``'s.

        Impulses that land within :data:`~agrosim.scenario.path.BREAKPOINT_MERGE_S` of each
        other are merged.
        """
        pairs: dict[float, float] = {}
        for a1, t1 in zip(self.amplitudes, self.times_s, strict=True):
            for a2, t2 in zip(other.amplitudes, other.times_s, strict=True):
                t = t1 + t2
                key = next((k for k in pairs if abs(k - t) <= BREAKPOINT_MERGE_S), t)
                pairs[key] = pairs.get(key, 0.0) + a1 * a2
        times = sorted(pairs)
        total = sum(pairs.values())
        return Shaper(
            tuple(pairs[k] / total for k in times),
            tuple(times),
            name or f"{self.name}×{other.name}",
        )


def _check_mode(f_n_hz: float, zeta: float) -> None:
    if not (math.isfinite(f_n_hz) and f_n_hz > 0):
        raise ScenarioError(f"mode frequency f_n = {f_n_hz!r} Hz must be finite and > 0")
    if not (math.isfinite(zeta) and 0 <= zeta < 1):
        raise ScenarioError(
            f"damping ratio ζ = {zeta!r} must be in [0, 1): an input shaper needs a mode that rings"
        )


def damped_period_s(f_n_hz: float, zeta: float) -> float:
    """T_d = 1 / (f_n √(1 − ζ²)) [s] of a mode with natural frequency f_n [Hz] and ratio ζ."""
    _check_mode(f_n_hz, zeta)
    return 1.0 / (f_n_hz * math.sqrt(1.0 - zeta**2))


def _k(zeta: float) -> float:
    return math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta**2))


def zv_shaper(f_n_hz: float, zeta: float = 0.0) -> Shaper:
    """Zero-vibration shaper, A = [1, K]/(1 + K), t = [0, T_d/2] (Singer & Seering 1990).

    Args:
        f_n_hz: Natural (undamped) frequency of the mode [Hz].
        zeta: Its damping ratio [1].
    """
    Td, K = damped_period_s(f_n_hz, zeta), _k(zeta)
    return Shaper((1 / (1 + K), K / (1 + K)), (0.0, Td / 2), "ZV")


def zvd_shaper(f_n_hz: float, zeta: float = 0.0) -> Shaper:
    """Zero-vibration-derivative shaper, A = [1, 2K, K²]/(1 + K)², t = [0, T_d/2, T_d].

    Args:
        f_n_hz: Natural (undamped) frequency of the mode [Hz].
        zeta: Its damping ratio [1].
    """
    Td, K = damped_period_s(f_n_hz, zeta), _k(zeta)
    d = (1 + K) ** 2
    return Shaper((1 / d, 2 * K / d, K * K / d), (0.0, Td / 2, Td), "ZVD")


def ei_closed_form(f_n_hz: float, v_tol: float = EI_VTOL) -> Shaper:
    """Undamped EI shaper, A = [(1 + V)/4, (1 − V)/2, (1 + V)/4], t = [0, T/2, T], T = 1/f_n."""
    _check_mode(f_n_hz, 0.0)
    T, v = 1.0 / f_n_hz, float(v_tol)
    return Shaper(((1 + v) / 4, (1 - v) / 2, (1 + v) / 4), (0.0, T / 2, T), "EI")


def _vector(a: Array, t: Array, omega: ArrayLike, zeta: float) -> NDArray[np.complex128]:
    """R(ω) = Σ A_i e^{ζω t_i} e^{i ω_d t_i} = C + iS of Singer & Seering, shaped like ω."""
    w = np.asarray(omega, dtype=float)[..., None]
    return np.sum(a * np.exp(zeta * w * t + 1j * w * math.sqrt(1 - zeta**2) * t), axis=-1)


def _ei_equations(x: Array, zeta: float, v_tol: float) -> Array:
    """The seven EI constraints (module doc), in units ω = 1 (T_d = 2π/√(1 − ζ²))."""
    a1, a2, a3, t2, t3, wl, wh = x
    a, t = np.array([a1, a2, a3]), np.array([0.0, t2, t3])
    wd = math.sqrt(1 - zeta**2)
    R = complex(_vector(a, t, 1.0, zeta))
    dR = complex(np.sum(a * (zeta * t + 1j * wd * t) * np.exp(zeta * t + 1j * wd * t)))
    env = math.exp(-zeta * t3)
    V = env * abs(R)
    dV = env * (-zeta * t3 * abs(R) + (R.conjugate() * dR).real / abs(R))
    Rl, Rh = (complex(_vector(a, t, w, zeta)) for w in (wl, wh))
    return np.array([a.sum() - 1, V - v_tol, dV, Rl.real, Rl.imag, Rh.real, Rh.imag])


def _lm(x0: Array, zeta: float, v_tol: float) -> Array:
    return least_squares(
        _ei_equations, x0, args=(zeta, v_tol), method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15
    ).x


_EI_SOLUTIONS: dict[tuple[float, float], tuple[float, ...]] = {}
"""Solved EI unknowns per (ζ, V_tol), in units ω = 1 (a neighbour is a warm start)."""
EI_CACHE_SIZE = 4096
"""Largest number of EI solutions kept."""


def _solve_ei(zeta: float, v_tol: float) -> tuple[float, ...]:
    """The EI unknowns (A1, A2, A3, t2, t3, ω_lo, ω_hi) in units ω = 1.

    Levenberg–Marquardt from the nearest solution already found (within Δζ = 0.05), else from
    the undamped closed form's pattern damped as ZVD is (amplitudes times K^i, times T_d/2 and
    T_d); if neither converges, continued in ζ from the undamped closed form in steps of ≤ 0.02.
    The solution family is smooth in ζ (:data:`EI_MAX_ZETA`), so every start gives the same
    shaper to rounding.
    """
    key = (zeta, v_tol)
    if key in _EI_SOLUTIONS:
        return _EI_SOLUTIONS[key]
    v = v_tol
    # the undamped EI's zeros: cos(π r) = −(1 − V)/(1 + V), r = ω_lo/ω and 2 − r = ω_hi/ω
    rl = math.acos(-(1 - v) / (1 + v)) / math.pi
    wd, K = math.sqrt(1 - zeta**2), _k(zeta)
    a = np.array([(1 + v) / 4, (1 - v) / 2 * K, (1 + v) / 4 * K * K])
    starts = [np.array([*(a / a.sum()), math.pi / wd, 2 * math.pi / wd, rl, 2 - rl])]
    near = [k for k in _EI_SOLUTIONS if k[1] == v and abs(k[0] - zeta) <= 0.05]
    if near:
        starts.insert(0, np.array(_EI_SOLUTIONS[min(near, key=lambda k: abs(k[0] - zeta))]))
    for x0 in starts:
        x = _lm(x0, zeta, v)
        if np.max(np.abs(_ei_equations(x, zeta, v))) <= EI_RESIDUAL_MAX:
            break
    else:
        x = np.array([(1 + v) / 4, (1 - v) / 2, (1 + v) / 4, math.pi, 2 * math.pi, rl, 2 - rl])
        for z in np.linspace(0.0, zeta, math.ceil(zeta / 0.02) + 1)[1:]:
            x = _lm(x, float(z), v)
    if len(_EI_SOLUTIONS) >= EI_CACHE_SIZE:
        _EI_SOLUTIONS.clear()
    _EI_SOLUTIONS[key] = tuple(float(e) for e in x)
    return _EI_SOLUTIONS[key]


def ei_shaper(f_n_hz: float, zeta: float = 0.0, v_tol: float = EI_VTOL) -> Shaper:
    """Extra-insensitive shaper of a damped mode, solved from its seven constraints (module doc).

    Levenberg–Marquardt from the undamped closed form (:func:`ei_closed_form`, whose
    zero-vibration frequencies are ω_lo/ω = arccos(−(1 − V)/(1 + V))/π and ω_hi/ω = 2 − ω_lo/ω)
    damped as ZVD is, or continued in ζ from it. Solutions are cached per (ζ, V_tol).

    Args:
        f_n_hz: Natural (undamped) frequency of the mode [Hz].
        zeta: Damping ratio [1], 0 ≤ ζ ≤ :data:`EI_MAX_ZETA`.
        v_tol: Vibration tolerated at the design frequency, 0 < V_tol < 1 [1].

    Raises:
        ScenarioError: bad arguments, or no solution meets the constraints to
            :data:`EI_RESIDUAL_MAX` with positive amplitudes.
    """
    _check_mode(f_n_hz, zeta)
    if not 0 < v_tol < 1:
        raise ScenarioError(f"EI tolerance V_tol = {v_tol!r} must be in (0, 1)")
    if zeta > EI_MAX_ZETA:
        raise ScenarioError(
            f"an EI shaper is designed for damping ratios up to {EI_MAX_ZETA:g}; the mode has "
            f"ζ = {zeta:.3g}: use zv or zvd"
        )
    x = np.array(_solve_ei(float(zeta), float(v_tol)))
    res = float(np.max(np.abs(_ei_equations(x, zeta, v_tol))))
    a1, a2, a3, t2, t3, _, _ = x
    if res > EI_RESIDUAL_MAX or min(a1, a2, a3) <= 0 or not 0 < t2 < t3:
        raise ScenarioError(
            f"no EI shaper for ζ = {zeta:.4g} (constraint residual {res:.2g}); use zv or zvd"
        )
    w = 2 * math.pi * f_n_hz
    total = a1 + a2 + a3
    return Shaper((a1 / total, a2 / total, a3 / total), (0.0, t2 / w, t3 / w), "EI")


def ei_zero_frequencies(zeta: float = 0.0, v_tol: float = EI_VTOL) -> tuple[float, float]:
    """ω_lo/ω and ω_hi/ω of the EI shaper's two zero-vibration frequencies [1]."""
    x = _solve_ei(float(zeta), float(v_tol))
    return x[5], x[6]


SINGLE = {"zv": zv_shaper, "zvd": zvd_shaper}


def single_mode_shaper(kind: str, f_n_hz: float, zeta: float, v_tol: float = EI_VTOL) -> Shaper:
    """The ``zv``, ``zvd`` or ``ei`` shaper of one mode (``v_tol`` is EI's)."""
    if kind == "ei":
        return ei_shaper(f_n_hz, zeta, v_tol)
    if kind not in SINGLE:
        raise ScenarioError(f"single-mode shaper {kind!r} is unknown; use zv, zvd or ei")
    return SINGLE[kind](f_n_hz, zeta)


def design_shaper(kind: ShaperName, modes: Sequence[Mode], v_tol: float = EI_VTOL) -> Shaper:
    """The shaper ``kind`` (:data:`agrosim.choices.SHAPER`) for the lowest oscillating modes.

    ``zv``, ``zvd``, ``ei`` shape the lowest underdamped mode; ``zv2``, ``zvd2`` convolve one
    factor per each of the two lowest (Singer & Seering 1990).

    Args:
        kind: Shaper name (not ``none``).
        modes: Linearised modes (:func:`agrosim.physics.modes.paper_drive_modes` or
            :func:`~agrosim.physics.modes.two_inertia_modes`); overdamped roots are skipped.
        v_tol: V_tol of an EI shaper [1].

    Raises:
        ScenarioError: an unknown kind, or fewer oscillating modes than the shaper needs.
    """
    SHAPER.check(kind)
    if kind not in DESIGNS:
        raise ScenarioError(f"shaper = {kind!r} designs no shaper; use one of {', '.join(DESIGNS)}")
    single, count = DESIGNS[kind]
    ringing = underdamped(tuple(modes))
    if len(ringing) < count:
        raise ScenarioError(
            f"shaper {kind} needs {count} oscillating mode(s); the pose has {len(ringing)} "
            "(the others are overdamped)"
        )
    out = single_mode_shaper(single, ringing[0].f_n_hz, ringing[0].zeta, v_tol)
    for m in ringing[1:count]:
        out = out.convolve(single_mode_shaper(single, m.f_n_hz, m.zeta, v_tol))
    return Shaper(out.amplitudes, out.times_s, "×".join([single.upper()] * count))


def residual_vibration(shaper: Shaper, f_n_hz: ArrayLike, zeta: float) -> Array:
    """Singer & Seering's residual vibration V(ω, ζ) of ``shaper`` (module doc) [1].

    1 for an unshaped command (a unit impulse); vectorised over ``f_n_hz``.

    Args:
        shaper: The impulse train.
        f_n_hz: Natural frequencies of the actual mode [Hz], any shape.
        zeta: Its damping ratio [1], 0 ≤ ζ < 1.
    """
    a, t = np.asarray(shaper.amplitudes), np.asarray(shaper.times_s)
    w = 2 * np.pi * np.asarray(f_n_hz, dtype=float)
    return np.exp(-zeta * w * t[-1]) * np.abs(_vector(a, t, w, zeta))


def sensitivity_curve(
    shaper: Shaper, f_design_hz: float, zeta: float, rel_errors: ArrayLike
) -> Array:
    """V of ``shaper`` when the mode's actual frequency is f_design (1 + ε), per ε given.

    The literature's normalised frequency (Singer & Seering 1990, Fig. 3; Singhose et al. 1994):
    ε is the error of the *mode* against the design. A controller whose estimate is off by δ
    (design f (1 + δ) for a mode at f) sees ε = 1/(1 + δ) − 1.
    """
    e = np.asarray(rel_errors, dtype=float)
    return residual_vibration(shaper, f_design_hz * (1 + e), zeta)


def insensitivity_band(
    shaper: Shaper,
    f_design_hz: float,
    zeta: float,
    v_tol: float = EI_VTOL,
    span: float = 0.6,
    n: int = 12001,
) -> tuple[float, float]:
    """The mode frequency errors ε_lo < 0 < ε_hi (of :func:`sensitivity_curve`) with V ≤ v_tol.

    Searched on ``n`` points of ε ∈ [−span, span] and refined by bisection to 1e-12;
    V ≤ v_tol (1 + 1e-9) counts as inside, since EI's hump touches V_tol at ε = 0 by design.

    Returns:
        (ε_lo, ε_hi) [1]; NaN if V > v_tol at ε = 0; ±span if the band reaches the search edge.
    """
    d = np.linspace(-span, span, n)
    limit = v_tol * (1 + 1e-9)
    ok = sensitivity_curve(shaper, f_design_hz, zeta, d) <= limit
    i0 = n // 2
    if not ok[i0]:
        return float("nan"), float("nan")

    def edge(step: int) -> float:
        i = i0
        while 0 < i < n - 1 and ok[i + step]:
            i += step
        if i in (0, n - 1):
            return float(d[i])
        inside, outside = float(d[i]), float(d[i + step])
        for _ in range(60):
            mid = 0.5 * (inside + outside)
            if sensitivity_curve(shaper, f_design_hz, zeta, mid) <= limit:
                inside = mid
            else:
                outside = mid
        return inside

    return edge(-1), edge(+1)

"""The damped-sine fit: known answers on synthetic signals, and the arm's simulated ringing."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from agrosim import build_plan, engines, variant
from agrosim.physics.dynamics import terms
from agrosim.physics.kinematics import forward, inverse
from agrosim.physics.modes import paper_drive_matrices, paper_drive_modes
from agrosim.studies.claims import braking_ring
from agrosim.studies.damped_sines import fit_damped_sines, matrix_pencil_poles
from agrosim.studies.ringing import fit_ring, project_ring

T = np.arange(0.0, 0.5, 1e-3)  # the 0.5 s tail at 1 ms, as the arm's
MODES = [(8.578, 12.2, 2.3e-3, 0.4), (17.6, 66.0, 0.8e-3, -1.1)]  # f [Hz], σ [1/s], A [m], φ


def signal(t: np.ndarray, modes, offset: float = -3.9e-3) -> np.ndarray:
    x = np.full_like(t, offset)
    for f, s, a, p in modes:
        x += a * np.exp(-s * t) * np.cos(2 * np.pi * f * t + p)
    return x


# --- known answers -------------------------------------------------------------------------------


def test_pencil_alone_is_exact_on_noise_free_data():
    # The matrix pencil is exact for an exact model order (Hua & Sarkar 1990): poles to 1e-6.
    s = matrix_pencil_poles(signal(T, MODES), 1e-3, 5)
    want = [complex(-sg, 2 * np.pi * f) for f, sg, _, _ in MODES] + [0j]
    for w in want:
        assert np.min(np.abs(s - w)) < 1e-6 * max(abs(w), 1.0)


def test_two_modes_noise_free_to_1e9():
    f = fit_damped_sines(T, signal(T, MODES), 2)
    assert f.success and f.relative_residual < 1e-9
    for m, (fr, sg, a, p) in zip(f.modes, MODES, strict=True):
        assert m.frequency_hz == pytest.approx(fr, rel=1e-9)
        assert m.decay_per_s == pytest.approx(sg, rel=1e-9)
        assert m.amplitude[0] == pytest.approx(a, rel=1e-8)
        assert m.phase_rad[0] == pytest.approx(p, abs=1e-8)
        assert m.zeta == pytest.approx(sg / np.hypot(sg, 2 * np.pi * fr), rel=1e-9)
    assert f.offset[0] == pytest.approx(-3.9e-3, rel=1e-9)
    np.testing.assert_allclose(f.evaluate(T)[:, 0], signal(T, MODES), atol=1e-13)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_two_modes_with_noise_within_five_standard_errors(seed):
    # White noise 2e-6 (0.1 % of the main amplitude): the errors lie within 5 Gauss–Newton
    # standard errors (a false failure has probability ~6e-7 per parameter).
    rng = np.random.default_rng(seed)
    x = signal(T, MODES) + rng.normal(scale=2e-6, size=T.size)
    f = fit_damped_sines(T, x, 2)
    for m, (fr, sg, _, _) in zip(f.modes, MODES, strict=True):
        assert abs(m.frequency_hz - fr) < 5 * m.frequency_std_hz
        assert abs(m.decay_per_s - sg) < 5 * m.decay_std_per_s
    main = f.modes[0]
    assert abs(main.zeta - 12.2 / np.hypot(12.2, 2 * np.pi * 8.578)) < 5 * main.zeta_std
    assert f.residual_rms[0] == pytest.approx(2e-6, rel=0.15)


def test_multichannel_shares_the_poles_and_keeps_per_channel_amplitudes():
    x = np.stack([signal(T, MODES), signal(T, MODES[:1], 0.0) * 0.5], axis=1)
    f = fit_damped_sines(T, x, 2)
    assert f.modes[0].frequency_hz == pytest.approx(8.578, rel=1e-9)
    assert f.modes[1].amplitude[1] == pytest.approx(0.0, abs=1e-12)
    assert f.modes[0].amplitude[1] == pytest.approx(0.5 * 2.3e-3, rel=1e-8)
    assert f.modes[0].amplitude_norm == pytest.approx(2.3e-3 * np.sqrt(1.25), rel=1e-8)


def test_one_mode_without_offset_and_a_late_time_origin():
    # Amplitudes refer to t0: A(t0) = A e^{−σ t0}; the phase advances by ω t0.
    x = signal(T, MODES[:1], 0.0)
    f = fit_damped_sines(T, x, 1, offset=False, t0_s=0.1)
    (m,) = f.modes
    fr, sg, a, p = MODES[0]
    assert m.amplitude[0] == pytest.approx(a * np.exp(-sg * 0.1), rel=1e-9)
    assert np.cos(m.phase_rad[0]) == pytest.approx(np.cos(p + 2 * np.pi * fr * 0.1), abs=1e-8)


def test_an_incomplete_model_is_biased_the_complete_one_is_not():
    # One mode fitted where two ring biases ζ by > 1 % though the second is 10× weaker; two modes
    # recover it to 1e-9: why the arm's ring is fitted with every mode it has.
    x = signal(T, [MODES[0], (17.6, 66.0, 0.2e-3, -1.1)])
    zeta = 12.2 / np.hypot(12.2, 2 * np.pi * 8.578)
    assert abs(fit_damped_sines(T, x, 1).modes[0].zeta - zeta) / zeta > 0.01
    assert fit_damped_sines(T, x, 2).modes[0].zeta == pytest.approx(zeta, rel=1e-9)


def test_zero_crossings_of_a_mean_subtracted_tail_are_biased():
    # The estimator the report used before: subtract the window's mean from a decaying signal and
    # time its zero crossings. On a pure 8.578 Hz ring it is off by more than 2 %; the fit by
    # less than 1e-9.
    x = signal(T, MODES[:1], 0.0)
    y = x - x.mean()
    i = np.flatnonzero(np.signbit(y[:-1]) != np.signbit(y[1:]))
    tc = T[i] - y[i] * (T[i + 1] - T[i]) / (y[i + 1] - y[i])
    crossings = 1.0 / (2.0 * np.mean(np.diff(tc)))
    assert abs(crossings - 8.578) / 8.578 > 0.02
    assert fit_damped_sines(T, x, 1, offset=False).modes[0].frequency_hz == pytest.approx(
        8.578, rel=1e-9
    )


def test_bad_inputs_are_refused():
    with pytest.raises(ValueError, match="n_modes"):
        fit_damped_sines(T, signal(T, MODES), 4)
    t = T.copy()
    t[10] += 1e-4
    with pytest.raises(ValueError, match="uniform"):
        fit_damped_sines(t, signal(T, MODES), 2)
    with pytest.raises(ValueError, match="seed"):
        fit_damped_sines(T, signal(T, MODES), 2, seed=[(8.0, 10.0)])


# --- the arm's ring ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def ring_iii(arm):
    run = engines.get("mujoco").simulate(build_plan(variant("III")))
    return run, braking_ring(arm, run)


def test_variant_iii_ring_after_braking_is_the_end_pose_modes_to_1_percent(ring_iii, arm):
    # A 3-mode fit of Δp (x, y, z) after braking, started model-free, against the linearised end
    # pose. Requirement: 1 %. Measured: ~1e-4 on mode 1's f_d (ζ 5e-4), 2.4e-3 on the strongly
    # damped elbow mode (it lives ~15 ms, 1/σ); the tail is mm-sized, so nearly linear.
    run, ring = ring_iii
    lin = paper_drive_modes(arm, inverse(arm, np.array(run.scenario.end_m)))
    assert len(ring.fit.modes) == 3 and ring.fit.relative_residual < 1e-3
    for fitted, m in zip(ring.fit.modes, lin, strict=True):  # both sorted by frequency
        assert fitted.frequency_hz == pytest.approx(m.f_d_hz, rel=0.01)
        assert fitted.zeta == pytest.approx(m.zeta, rel=0.01)
    main = ring.by_amplitude[0]
    assert main.frequency_hz == pytest.approx(lin[0].f_d_hz, rel=1e-3)  # measured 1.1e-4
    assert main.zeta == pytest.approx(lin[0].zeta, rel=2e-3)  # measured 5.3e-4
    # the fit's offset is the static sag at the end pose (the linearisation's q*)
    q_eq = paper_drive_matrices(arm, inverse(arm, np.array(run.scenario.end_m)))[0]
    sag = forward(arm, q_eq) - np.array(run.scenario.end_m)
    np.testing.assert_allclose(ring.fit.offset, sag, atol=1e-7)


def test_fixed_pole_projection_matches_the_free_fit(ring_iii):
    # The shaping study measures each run's ring on the unshaped ring's poles; on the unshaped
    # run itself that must give back the free fit's amplitudes (to its residual, ~1e-4).
    run, ring = ring_iii
    amps, offset, total = project_ring(
        run, [(m.frequency_hz, m.decay_per_s) for m in ring.fit.modes]
    )
    np.testing.assert_allclose(amps, [m.amplitude_norm for m in ring.fit.modes], rtol=1e-9)
    np.testing.assert_allclose(offset, ring.fit.offset, atol=1e-12)
    assert total > max(amps)  # the modes add up


def test_engines_ring_alike(ring_iii):
    # The batched analytic engine rings as MuJoCo does: fitted frequencies to 1e-6.
    _, ring = ring_iii
    rk4 = fit_ring(engines.get("analytic-rk4").simulate(build_plan(variant("III"))))
    for a, b in zip(rk4.modes, ring.fit.modes, strict=True):
        assert a.frequency_hz == pytest.approx(b.frequency_hz, rel=1e-6)


def _release(arm, q_cmd: np.ndarray, dq0: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The analytic arm (derived EOM, absolute damper) released at rest from q* + δq0."""
    k, c = np.array(arm.stiffness_nm_per_rad), np.array(arm.damping_nms_per_rad)
    q_eq = paper_drive_matrices(arm, q_cmd)[0]

    def rhs(_t, y):
        q, qd = y[:3], y[3:]
        M, h, G = terms(arm, q, qd)
        return np.concatenate([qd, np.linalg.solve(M, k * (q_cmd - q) - c * qd - h - G)])

    y0 = np.concatenate([q_eq + dq0, np.zeros(3)])
    sol = solve_ivp(rhs, (t[0], t[-1]), y0, method="DOP853", t_eval=t, rtol=1e-12, atol=1e-14)
    return sol.y[:3].T - q_eq


@pytest.mark.parametrize("p", [(-0.3, 1.25, 1.0), (1.8, 0.0, 1.2)], ids=["end of III", "far"])
def test_release_from_a_displaced_state_rings_at_all_three_modes(arm, p):
    # Released from δq0 = 1e-5 rad per joint: the nonlinear terms are ~1e-5 of the linear ones
    # and the integrator's tolerance 1e-12, so every mode's f_d and ζ match to 1e-4 (measured
    # ~1e-6 … 1e-5).
    q = inverse(arm, np.array(p))
    t = np.arange(0.0, 0.4, 1e-3)
    lin = paper_drive_modes(arm, q)
    f = fit_damped_sines(t, _release(arm, q, np.full(3, 1e-5), t), 3)
    for m, fm in zip(lin, f.modes, strict=True):
        assert fm.frequency_hz == pytest.approx(m.f_d_hz, rel=1e-4)
        assert fm.zeta == pytest.approx(m.zeta, rel=1e-4)

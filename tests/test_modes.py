"""The linearised modes: known answers, MuJoCo's finite differences, the two-inertia drive, the
modal map and ``agrosim modes``."""

from __future__ import annotations

import functools
import json
import re
import subprocess
import sys

import numpy as np
import pytest

from agrosim import variant
from agrosim.choices import DAMPER
from agrosim.errors import ScenarioError
from agrosim.model import load_parameters
from agrosim.physics.dynamics import gravity, terms
from agrosim.physics.kinematics import inverse
from agrosim.physics.modes import (
    paper_drive_matrices,
    paper_drive_modes,
    qep_residual,
    quadratic_modes,
    shape_summary,
    two_inertia_equilibrium,
    two_inertia_matrices,
    two_inertia_modes,
)
from agrosim.studies.linearisation import (
    arm_model,
    euler_inverse_eigenvalues,
    linearisation_model,
    log_eigenvalues,
    relative_gaps,
    richardson_eigenvalues,
    transition_matrix,
)
from agrosim.studies.modal_map import modes_along, workspace_map


def test_single_oscillator_by_hand():
    # m = 2 kg, c = 4 N·s/m, k = 50 N/m: ω_n = 5 rad/s, ζ = c / (2 √(k m)) = 0.2.
    (mode,) = quadratic_modes([[2.0]], [[4.0]], [[50.0]])
    assert mode.omega_n_rad_s == pytest.approx(5.0, rel=1e-14)
    assert mode.zeta == pytest.approx(0.2, rel=1e-14)
    assert mode.f_d_hz == pytest.approx(5.0 * np.sqrt(1 - 0.04) / (2 * np.pi), rel=1e-14)
    assert not mode.overdamped


def test_overdamped_roots_are_reported_as_such():
    modes = quadratic_modes([[1.0]], [[10.0]], [[1.0]])  # ζ = 5: two real roots
    assert len(modes) == 2 and all(m.overdamped and m.zeta == 1.0 for m in modes)


def test_arm_modes_match_the_state_matrix_eigenvalues(arm):
    q_cmd = np.array([0.6, 0.3, -1.2])
    _, M, C, K = paper_drive_matrices(arm, q_cmd)
    modes = quadratic_modes(M, C, K)
    n = M.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    lam = np.linalg.eigvals(A)
    lam = np.sort_complex(lam[lam.imag > 0])
    got = np.sort_complex(np.array([m.eigenvalue for m in modes]))
    np.testing.assert_allclose(got, lam, rtol=1e-12)
    for m in modes:
        assert qep_residual(M, C, K, m) < 1e-14


# --- more known answers --------------------------------------------------------------------------


def test_rayleigh_damping_known_answer():
    # C = αK + βM keeps the undamped modes and gives ζ_i = (α ω_i + β / ω_i) / 2 (Rayleigh,
    # Caughey); ω_i² are the eigenvalues of (K, M). Rounding only: 1e-10.
    rng = np.random.default_rng(1)
    a = rng.normal(size=(4, 4))
    M = a @ a.T + 4 * np.eye(4)
    b = rng.normal(size=(4, 4))
    K = 100 * (b @ b.T + np.eye(4))
    alpha, beta = 2e-3, 0.5
    modes = quadratic_modes(M, alpha * K + beta * M, K)
    w = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(M, K)).real))
    np.testing.assert_allclose([m.omega_n_rad_s for m in modes], w, rtol=1e-10)
    np.testing.assert_allclose([m.zeta for m in modes], (alpha * w + beta / w) / 2, rtol=1e-10)


def test_damper_readings_give_identical_modes_at_rest(arm):
    # ∂τ/∂θ and ∂τ/∂θ̇ are the same for both readings (module doc): bit-identical matrices.
    for q in POSES(arm).values():
        a = paper_drive_matrices(arm, q, reading="absolute")
        r = paper_drive_matrices(arm, q, reading="relative")
        for x, y in zip(a, r, strict=True):
            np.testing.assert_array_equal(x, y)
    with pytest.raises(ScenarioError, match="unknown"):
        paper_drive_modes(arm, POSES(arm)["end of III"], reading="viscous")  # type: ignore[arg-type]


def test_end_pose_modes_and_their_shapes(arm):
    # The end pose of Table 1's path: the in-plane shoulder mode lowest, the joint-1 swing
    # decoupled (M12 = M13 = 0, ∂G/∂θ1 = 0: its shape is exactly θ1), the elbow mode highest.
    modes = paper_drive_modes(arm, POSES(arm)["end of III"])
    assert [m.overdamped for m in modes] == [False] * 3
    assert abs(modes[1].shape[0]) == pytest.approx(1.0, abs=1e-12)
    assert shape_summary(modes[1]) == "θ1 +1.000"
    assert shape_summary(modes[0]).startswith("θ2 +") and "θ3 +" in shape_summary(modes[0])
    assert shape_summary(modes[2]).startswith("θ3 +") and "θ2 -" in shape_summary(modes[2])


# --- MuJoCo's finite-difference linearisation ----------------------------------------------------


def POSES(arm) -> dict[str, np.ndarray]:  # noqa: N802 -- a table of named poses
    return {
        name: inverse(arm, np.array(p))
        for name, p in {
            "end of III": (-0.3, 1.25, 1.0),
            "start of III": (0.5, 0.5, 0.0),
            "far reach": (1.8, 0.0, 1.2),
            "near the column": (0.3, 0.25, 1.8),
        }.items()
    }


@functools.lru_cache(maxsize=2)
def _mj(reading: str):
    arm = load_parameters()
    return arm_model(arm.stiffness_nm_per_rad, arm.damping_nms_per_rad, reading)  # type: ignore[arg-type]


def _eigenvalues(modes) -> np.ndarray:
    return np.array([m.eigenvalue for m in modes])


@pytest.mark.parametrize("reading", DAMPER.values)
@pytest.mark.parametrize("pose", ["end of III", "start of III", "far reach", "near the column"])
def test_mujoco_finite_differences_agree_to_1e6(arm, pose, reading):
    # MuJoCo 4.0.1's mjd_transitionFD refuses RK4; its semi-implicit Euler step (implicit
    # damping off) is inverted exactly (studies.linearisation), which leaves only the central
    # differences' error: measured 5e-15 … 1.2e-10. Requirement: 1e-6 relative.
    q = POSES(arm)[pose]
    ref = _eigenvalues(paper_drive_modes(arm, q, reading=reading))
    lam = euler_inverse_eigenvalues(_mj(reading), q, eps=1e-6)
    assert relative_gaps(lam, ref).max() < 1e-6


def test_mujoco_log_mu_over_h_richardson_agrees_to_1e6(arm):
    # The other route: λ = log(μ)/h of the finite-difference transition matrix, first order in h
    # for Euler, Richardson-extrapolated over h = 2e-5, 1e-5, 5e-6 (measured ≤ 7e-8).
    q = POSES(arm)["end of III"]
    lam, plain = richardson_eigenvalues(_mj("absolute"), q, 2e-5, 3e-4, "EULER")
    ref = _eigenvalues(paper_drive_modes(arm, q))
    assert relative_gaps(lam, ref).max() < 1e-6
    assert relative_gaps(plain, ref).min() > 1e-5  # why the plain route is not used


def test_mujoco_plain_log_error_is_first_order_in_the_step(arm):
    # Halving h halves the gap (ratio 2 within 2 %); at the engine's 0.25 ms it exceeds 1e-3.
    q = POSES(arm)["end of III"]
    ref = _eigenvalues(paper_drive_modes(arm, q))
    errs = []
    for h in (1e-5, 5e-6, 2.5e-4):
        A = transition_matrix(linearisation_model(_mj("absolute"), h, "EULER", True), q, 1e-3)
        errs.append(relative_gaps(log_eigenvalues(A, h), ref))
    np.testing.assert_allclose(errs[0] / errs[1], 2.0, rtol=0.02)
    assert errs[2].min() > 1e-3


def test_workspace_map_points_agree_with_mujoco(arm):
    # Three points of the map re-derived by MuJoCo's finite differences: the map is the model
    # MuJoCo simulates, to 1e-6.
    k, c = arm.stiffness_nm_per_rad, arm.damping_nms_per_rad
    wmap = workspace_map(arm, k, c, theta1_rad=0.3, step_m=0.25)
    inside = np.argwhere(np.isfinite(wmap.lowest_f_n_hz))
    for i, j in inside[[0, len(inside) // 2, -1]]:
        r, z = wmap.r_m[j], wmap.z_m[i]
        p = np.array([r * np.cos(0.3), r * np.sin(0.3), z])
        lam = euler_inverse_eigenvalues(_mj("absolute"), inverse(arm, p))
        f_n = np.sort(np.abs(lam)) / (2 * np.pi)
        np.testing.assert_allclose(f_n, wmap.f_n_hz[i, j, :3], rtol=1e-6)


# --- along a path and over the workspace ---------------------------------------------------------


def test_modes_along_a_path_end_on_the_end_pose(arm):
    s = variant("III")
    k, c = arm.stiffness_nm_per_rad, arm.damping_nms_per_rad
    pm = modes_along(s.motion, arm, k, c, 7)
    assert pm.table.f_n_hz.shape == (7, 3)
    end = paper_drive_modes(arm, POSES(arm)["end of III"])
    np.testing.assert_allclose(pm.table.f_n_hz[-1], [m.f_n_hz for m in end], rtol=1e-12)
    np.testing.assert_allclose(pm.table.q_cmd[0], POSES(arm)["start of III"], atol=1e-12)
    assert pm.table.azimuthal[-1].tolist() == [False, True, False]
    # the lowest mode is lowest at the end pose: why the shaper is designed there by default
    assert np.argmin(pm.table.f_n_hz[:, 0]) == 6


def test_workspace_map_is_nan_out_of_reach_and_softens_with_reach(arm):
    k, c = arm.stiffness_nm_per_rad, arm.damping_nms_per_rad
    wmap = workspace_map(arm, k, c)
    low = wmap.lowest_f_n_hz
    r, z = np.meshgrid(wmap.r_m, wmap.z_m)
    dist = np.hypot(r, z - arm.lambda1)
    assert np.isnan(low[dist > arm.l2 + arm.l3]).all()
    assert np.isfinite(low[dist < arm.l2 + arm.l3 - 0.05]).all()
    # at shoulder height the lowest mode softens as the arm reaches out (M grows, k fixed)
    row = low[np.argmin(np.abs(wmap.z_m - arm.lambda1))]
    ok = np.isfinite(row)
    assert np.all(np.diff(row[ok]) < 0)
    # θ1 does not matter (M and G do not depend on it)
    other = workspace_map(arm, k, c, theta1_rad=2.0).lowest_f_n_hz
    np.testing.assert_allclose(other, low, rtol=1e-12)


# --- the two-inertia drive -----------------------------------------------------------------------

DRIVE = {
    "rotor_inertia": 1.5,
    "stiffness": (25000.0,) * 3,
    "transmission_damping": np.full(3, 200.0),
    "bearing_damping": 200.0,
    "kp": 5e4,
    "kd": 600.0,
}


def test_two_inertia_equilibrium_balances_both_springs(arm):
    q_cmd = POSES(arm)["end of III"]
    q, theta = two_inertia_equilibrium(arm, q_cmd, DRIVE["stiffness"], DRIVE["kp"])
    G = gravity(arm, q)
    np.testing.assert_allclose(25000.0 * (theta - q), G, atol=1e-9)
    np.testing.assert_allclose(5e4 * (q_cmd - theta), G, atol=1e-9)


def _two_inertia_rhs(arm, x, q_cmd, d) -> np.ndarray:
    """The nonlinear equations of the module doc (Spong 1987), command held."""
    B, k, ct, cb, kp, kd = (
        np.broadcast_to(np.asarray(d[n], float), (3,))
        for n in (
            "rotor_inertia",
            "stiffness",
            "transmission_damping",
            "bearing_damping",
            "kp",
            "kd",
        )
    )
    q, th, qd, thd = x[:3], x[3:6], x[6:9], x[9:]
    M, h, G = terms(arm, q, qd)
    tau_s = k * (th - q) + ct * (thd - qd)
    qdd = np.linalg.solve(M, tau_s - cb * qd - h - G)
    thdd = (kp * (q_cmd - th) - kd * thd - tau_s) / B
    return np.concatenate([qd, thd, qdd, thdd])


@pytest.mark.parametrize("damped", [False, True])
def test_two_inertia_matrices_are_the_jacobian_of_the_equations(arm, damped):
    # Central differences of the nonlinear equations at the equilibrium (step 1e-6) equal
    # −M6⁻¹[K6, C6] to truncation and rounding, 1e-6 of the largest entry.
    d = dict(DRIVE)
    if not damped:
        d["transmission_damping"], d["bearing_damping"] = 0.0, 0.0
    q_cmd = POSES(arm)["end of III"]
    q, th, M6, C6, K6 = two_inertia_matrices(arm, q_cmd, **d)
    x0 = np.concatenate([q, th, np.zeros(6)])
    assert np.abs(_two_inertia_rhs(arm, x0, q_cmd, d)).max() < 1e-9  # at rest
    J = np.empty((12, 12))
    for i in range(12):
        e = np.zeros(12)
        e[i] = 1e-6
        J[:, i] = (
            _two_inertia_rhs(arm, x0 + e, q_cmd, d) - _two_inertia_rhs(arm, x0 - e, q_cmd, d)
        ) / 2e-6
    expect = -np.linalg.solve(M6, np.hstack([K6, C6]))
    np.testing.assert_allclose(J[6:], expect, atol=1e-6 * np.abs(expect).max())


def test_two_inertia_with_a_locked_motor_is_the_paper_drive(arm):
    # K_p → ∞ locks the motor to the command: the link sees k and a damper c_t + c_b to ground,
    # the paper's absolute reading. Corrections ~ k/K_p = 2.5e-6 at K_p = 1e10: 1e-4 tolerance.
    q_cmd = POSES(arm)["end of III"]
    kp = 1e10
    link = two_inertia_modes(arm, q_cmd, 1.5, 25000.0, 150.0, 50.0, kp, 2 * np.sqrt(kp * 1.5))[:3]
    paper = paper_drive_modes(arm, q_cmd, damping=np.full(3, 200.0))
    np.testing.assert_allclose([m.f_n_hz for m in link], [m.f_n_hz for m in paper], rtol=1e-4)
    np.testing.assert_allclose([m.zeta for m in link], [m.zeta for m in paper], rtol=1e-4)


def test_two_inertia_modes_count_and_residuals(arm):
    # 6 DOF, 12 eigenvalues: each underdamped mode counts twice, each real root once; every
    # eigenpair solves the 6-DOF QEP to rounding; shapes name link and motor coordinates.
    q_cmd = POSES(arm)["end of III"]
    modes = two_inertia_modes(arm, q_cmd, **DRIVE)
    _, _, M6, C6, K6 = two_inertia_matrices(arm, q_cmd, **DRIVE)
    assert max(qep_residual(M6, C6, K6, m) for m in modes) < 1e-14
    assert sum(1 if m.overdamped else 2 for m in modes) == 12
    assert all(m.shape.shape == (6,) for m in modes)
    assert "m2" in shape_summary(modes[0])  # the lowest mode moves the shoulder's motor too


# --- the command ---------------------------------------------------------------------------------


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "agrosim.cli", *args], capture_output=True, text=True, check=False
    )


def test_modes_at_a_pose_prints_the_table_and_the_mujoco_check(arm):
    r = run("modes", "--pose", "-0.3", "1.25", "1.0")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    rows = [ln.split() for ln in lines if ln.strip()[:1].isdigit()]
    modes = paper_drive_modes(arm, POSES(arm)["end of III"])
    assert [float(row[1]) for row in rows] == pytest.approx([m.f_n_hz for m in modes], abs=1e-4)
    assert [float(row[2]) for row in rows] == pytest.approx([m.f_d_hz for m in modes], abs=1e-4)
    assert [float(row[3]) for row in rows] == pytest.approx([m.zeta for m in modes], abs=1e-4)
    found = re.search(r"mjd_transitionFD .* agrees to (\S+) ", r.stdout)
    assert found is not None and float(found.group(1)) < 1e-6


def test_modes_along_a_path_writes_json_and_the_map(tmp_path, arm):
    out = tmp_path / "m"
    r = run("modes", "--path", "--variant", "III", "--samples", "5", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == [
        ".agrosim-run.json",  # the output folder's manifest
        "modes.json",
        "workspace_map.png",
    ]
    data = json.loads((out / "modes.json").read_text())
    assert len(data["path"]["t_s"]) == 5
    end = paper_drive_modes(arm, POSES(arm)["end of III"])
    assert data["path"]["f_n_hz"][-1] == pytest.approx([m.f_n_hz for m in end], rel=1e-12)
    lo, hi = data["workspace_map"]["lowest_f_n_range_hz"]
    assert lo < end[0].f_n_hz < hi
    from PIL import Image

    img = np.asarray(Image.open(out / "workspace_map.png").convert("RGB")).astype(int)
    red = (img[..., 0] > 200) & (img[..., 1] < 60) & (img[..., 2] < 60)
    assert red.sum() > 50  # the path is drawn


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--pose", "3", "0", "1"], "reachable distances are 0 to 2 m"),
        (["--pose", "0.5", "0.5", "0", "--vmax", "2"], "--vmax describes a path"),
        (["--path"], "give --variant"),
        (["--path", "--variant", "III", "--samples", "1"], "at least 2"),
        (["--variant", "III"], "one of the arguments --pose --path is required"),
    ],
)
def test_modes_bad_input_is_one_line_exit_2(args, needle):
    r = run("modes", *args)
    assert r.returncode == 2, r.stdout
    assert needle in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr

"""FK/IK round trips on both branches, Jacobian and its derivative against finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from tests.conftest import random_joint_angles

from agrosim.errors import WorkspaceError
from agrosim.physics.kinematics import forward, inverse, jacobian, jacobian_dot, joint_motion
from agrosim.scenario import variant


@pytest.mark.parametrize("branch", ["up", "down"])
def test_ik_fk_round_trip(arm, branch):
    rng = np.random.default_rng(1)
    q = random_joint_angles(rng, 2000)
    q[:, 1] = rng.uniform(-np.pi / 2, np.pi / 2, q.shape[0])
    p = forward(arm, q)
    p = p[np.hypot(p[:, 0], p[:, 1]) > 1e-3]
    q_ik = inverse(arm, p, branch)
    np.testing.assert_allclose(forward(arm, q_ik), p, rtol=0, atol=1e-12)
    assert np.all(q_ik[:, 2] <= 0) if branch == "up" else np.all(q_ik[:, 2] >= 0)


def test_ik_recovers_the_configuration_of_its_branch(arm):
    rng = np.random.default_rng(2)
    q = random_joint_angles(rng, 500)
    q[:, 0] = rng.uniform(-3, 3, 500)
    q[:, 1] = rng.uniform(-1.2, 1.2, 500)
    rho = arm.l2 * np.cos(q[:, 1]) + arm.l3 * np.cos(q[:, 1] + q[:, 2])
    q = q[rho > 1e-2]  # P in front of the base axis, so θ1 = atan2(p_y, p_x)
    for branch, sel in (("up", q[:, 2] < 0), ("down", q[:, 2] > 0)):
        np.testing.assert_allclose(inverse(arm, forward(arm, q[sel]), branch), q[sel], atol=1e-10)


def test_known_pose(arm):
    # Stretched horizontally along +x: P = (2, 0, 1). Turned to +y, link 2 up, link 3 level:
    # P = (0, 1, 2). Both by hand from Fig. 1's geometry.
    np.testing.assert_allclose(forward(arm, [0, 0, 0]), [2, 0, 1], atol=1e-15)
    np.testing.assert_allclose(
        forward(arm, [np.pi / 2, np.pi / 2, -np.pi / 2]), [0, 1, 2], atol=1e-15
    )
    np.testing.assert_allclose(
        inverse(arm, [0, 1, 2]), [np.pi / 2, np.pi / 2, -np.pi / 2], atol=1e-12
    )


def _fd(f, x, h=1e-6):
    cols = []
    for i in range(x.shape[-1]):
        e = np.zeros(x.shape[-1])
        e[i] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.stack(cols, axis=-1)


def test_jacobian_against_finite_differences(arm):
    q = random_joint_angles(np.random.default_rng(3), 300)
    np.testing.assert_allclose(jacobian(arm, q), _fd(lambda x: forward(arm, x), q), atol=1e-8)


def test_jacobian_dot_against_finite_differences(arm):
    rng = np.random.default_rng(4)
    q = random_joint_angles(rng, 300)
    qd = rng.normal(0, 2, q.shape)
    h = 1e-6
    fd = (jacobian(arm, q + h * qd) - jacobian(arm, q - h * qd)) / (2 * h)
    np.testing.assert_allclose(jacobian_dot(arm, q, qd), fd, atol=1e-7)


@pytest.mark.parametrize("branch", ["up", "down"])
def test_joint_rates_against_finite_differences_of_ik(arm, branch):
    s = variant("III", branch=branch)
    t = np.linspace(0.01, s.duration_s - 0.01, 400)
    t = t[np.min(np.abs(t[:, None] - np.array(s.path.profile.breakpoints_s)), axis=1) > 1e-3]
    p, v, a = s.path.evaluate(t)
    q, qd, qdd = joint_motion(arm, p, v, a, branch)
    h = 1e-5
    q_p = inverse(arm, s.path.evaluate(t + h)[0], branch)
    q_m = inverse(arm, s.path.evaluate(t - h)[0], branch)
    np.testing.assert_allclose(qd, (q_p - q_m) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(qdd, (q_p - 2 * q + q_m) / h**2, atol=1e-3)


def test_unreachable_and_base_axis_points_raise(arm):
    with pytest.raises(WorkspaceError, match=r"\(3, 0, 1\).*reachable distances are 0 to 2 m"):
        inverse(arm, [3.0, 0.0, 1.0])
    with pytest.raises(WorkspaceError, match="base axis"):
        inverse(arm, [0.0, 0.0, 0.5])
    with pytest.raises(WorkspaceError, match="not finite"):
        inverse(arm, [np.nan, 0.0, 0.5])
    with pytest.raises(WorkspaceError, match="singular"):
        joint_motion(arm, [2.0, 0.0, 1.0], [0, 0, 0], [0, 0, 0])


def test_closed_form_jacobian_solve_and_determinant(arm):
    from agrosim.physics.kinematics import jacobian_determinant, jacobian_solve

    rng = np.random.default_rng(9)
    q = random_joint_angles(rng, 500)
    rhs = rng.normal(size=q.shape)
    J = jacobian(arm, q)
    np.testing.assert_allclose(jacobian_determinant(arm, q), np.linalg.det(J), atol=1e-12)
    x = jacobian_solve(arm, q, rhs)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", J, x), rhs, atol=1e-9)


@pytest.mark.parametrize("branch", ["up", "down"])
def test_joint_motion_solves_the_jacobian_equations(arm, branch):
    """The cylindrical closed form equals q̇ = J⁻¹ v and q̈ = J⁻¹ (a − J̇ q̇) by matrices."""
    rng = np.random.default_rng(11)
    q_true = random_joint_angles(rng, 400)
    p = forward(arm, q_true)
    v, a = rng.normal(0, 1, p.shape), rng.normal(0, 5, p.shape)
    q, qd, qdd = joint_motion(arm, p, v, a, branch)
    J = jacobian(arm, q)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", J, qd), v, atol=1e-9)
    lhs = np.einsum("nij,nj->ni", J, qdd) + np.einsum("nij,nj->ni", jacobian_dot(arm, q, qd), qd)
    np.testing.assert_allclose(lhs, a, atol=1e-8)


def test_the_ik_memo_hands_out_arrays_of_their_own_and_only_where_asked():
    import threading

    from agrosim import build_plan
    from agrosim.scenario.path import memoised_ik

    ref = variant("III").motion
    t = np.linspace(0, ref.duration_s, 101)
    with memoised_ik():
        arm = build_plan(variant("III")).nominal
        first = ref.at(arm, t)
        first[1][:] = 0.0  # a caller's own array
        again = ref.at(arm, t)
        assert all(a.flags.writeable for a in again) and ref.p_cmd(t).flags.writeable
        assert np.abs(again[1]).max() > 0.1
        seen = {}
        thread = threading.Thread(target=lambda: seen.update(depth=memo_depth()))
        thread.start()
        thread.join()
        assert seen["depth"] == 0 and memo_depth() == 1  # another thread is not inside
    assert memo_depth() == 0


def memo_depth() -> int:
    from agrosim.scenario.path import _IK_MEMO

    return _IK_MEMO.depth

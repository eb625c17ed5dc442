"""Pick cycles: Ruckig's motions as pieces, segments, lines, tasks, both planners, the optimum."""

from __future__ import annotations

import itertools
import math
import re

import numpy as np
import pytest

from agrosim import Scenario, choices
from agrosim.errors import ScenarioError, SimulationError, WorkspaceError
from agrosim.physics.kinematics import inverse
from agrosim.scenario.path import Reference
from agrosim.scenario.segments import (
    Hold,
    JointMove,
    PiecewiseReference,
    ShapedMove,
    junction_gaps,
)
from agrosim.scenario.task import PickTask, canopy_fruits, default_limits, load_task
from agrosim.scenario.timing import LineGeometry, line_usage, time_line
from agrosim.scenario.trajectories import JointLimits, ruckig_pieces
from agrosim.studies.cycle_agrosim import AgrosimOptions, plan_agrosim
from agrosim.studies.cycle_baseline import plan_baseline
from agrosim.studies.cycle_plan import PERIOD_S, cycle_context, settle_time, window_maxima

LIMITS = JointLimits((2 * math.pi,) * 3, (18.8, 15.4, 15.8), (238.0, 188.0, 200.0))
HOME = (0.6, 0.4, 0.6)
TWO_FRUITS = ((-0.15, 1.25, 0.95), (0.3, 1.2, 1.1))


@pytest.fixture(scope="module")
def rk4():
    from agrosim.engines import get

    return get("analytic-rk4")


# --- Ruckig's motions as exact pieces -------------------------------------------------------


@pytest.mark.parametrize(
    ("start", "target"),
    [
        (([0, 0, 0], [0, 0, 0], [0, 0, 0]), ([1, 0.5, -0.2], [0, 0, 0], [0, 0, 0])),
        (([0, 0.1, 0], [1, 0, 0], [0, 0, 0]), ([1, 0.5, -0.2], [0.5, 0.2, 0], [0, 0, 0])),
        # a start above the speed limit: Ruckig prepends its braking phases
        (([0, 0, 0], [7, 0, 0], [30, 0, 0]), ([1, 0.5, -0.2], [0, 0, 0], [0, 0, 0])),
    ],
)
@pytest.mark.parametrize("period", [None, 1e-3])
def test_pieces_are_ruckig_s_own_trajectory(start, target, period):
    """Position, velocity and acceleration of the pieces equal ``Trajectory.at_time`` to 1e-12
    (both evaluate the same cubics; the gap is rounding of sums of ~10 terms of order 1)."""
    from ruckig import DurationDiscretization, InputParameter, Ruckig, Trajectory

    pieces = ruckig_pieces(start, target, [6.28] * 3, [20] * 3, [200] * 3, period)
    inp = InputParameter(3)
    inp.current_position, inp.current_velocity, inp.current_acceleration = start
    inp.target_position, inp.target_velocity, inp.target_acceleration = target
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [6.28] * 3, [20] * 3, [200] * 3
    if period:
        inp.duration_discretization = DurationDiscretization.Discrete
    traj = Trajectory(3)
    (Ruckig(3, period) if period else Ruckig(3)).calculate(inp, traj)
    assert pieces.duration_s == pytest.approx(traj.duration, abs=1e-15)
    if period:
        assert pieces.duration_s / period == pytest.approx(round(pieces.duration_s / period))
    t = np.linspace(0.0, traj.duration + 0.05, 1201)
    ours = np.concatenate(pieces.evaluate(t)[:3], axis=-1)
    theirs = np.array([np.concatenate(traj.at_time(float(x))) for x in t])
    assert np.max(np.abs(ours - theirs)) < 1e-12


def test_pieces_derivatives_are_consistent():
    pieces = ruckig_pieces(
        ([0, 0, 0], [0, 0, 0], [0, 0, 0]),
        ([1, -1, 2], [0] * 3, [0] * 3),
        [3] * 3,
        [10] * 3,
        [100] * 3,
    )
    t = np.linspace(0, pieces.duration_s, 40001)
    x, v, a, j = pieces.evaluate(t)
    # central differences of exact cubics: O(h²) error, h = T/40000 ≈ 4e-5 s
    np.testing.assert_allclose(np.gradient(x, t, axis=0)[1:-1], v[1:-1], atol=1e-6)
    np.testing.assert_allclose(np.gradient(v, t, axis=0)[1:-1], a[1:-1], atol=2e-3)
    assert np.max(np.abs(v)) <= 3 + 1e-12 and np.max(np.abs(a)) <= 10 + 1e-12
    assert np.max(np.abs(j)) == pytest.approx(100)
    fast = pieces.time_scaled(2.0)
    assert fast.duration_s == pytest.approx(pieces.duration_s / 2)
    np.testing.assert_allclose(fast.evaluate(t / 2)[1], 2 * v, atol=1e-12)
    np.testing.assert_allclose(fast.evaluate(t / 2)[3], 8 * j, atol=1e-9)


def test_one_axis_rest_to_rest_is_the_textbook_profile():
    """Distance D with v, a both reached: T = D/v + v/a + a/j (the seven-phase S-curve)."""
    D, v, a, j = 1.5, 1.0, 4.0, 40.0
    pieces = ruckig_pieces(([0], [0], [0]), ([D], [0], [0]), [v], [a], [j])
    assert pieces.duration_s == pytest.approx(D / v + v / a + a / j, rel=1e-12)


# --- segments -------------------------------------------------------------------------------


def test_piecewise_reference_runs_segments_back_to_back(arm):
    q0, q1 = inverse(arm, np.array(HOME)), inverse(arm, np.array(TWO_FRUITS[0]))
    z = np.zeros(3)
    out = JointMove(ruckig_pieces((q0, z, z), (q1, z, z), *LIMITS.as_arrays()), arm)
    back = JointMove(ruckig_pieces((q1, z, z), (q0, z, z), *LIMITS.as_arrays()), arm)
    ref = PiecewiseReference((out, Hold(tuple(q1), 0.3, arm), back), ("move", "dwell", "return"))
    T1 = out.duration_s
    assert ref.duration_s == pytest.approx(T1 + 0.3 + back.duration_s)
    assert T1 in ref.breakpoints_s and T1 + 0.3 in ref.breakpoints_s
    t = np.linspace(-0.1, ref.duration_s + 0.1, 3001)
    p, _, qd, _ = ref.at(arm, t)
    np.testing.assert_allclose(ref.p_cmd(t), p, atol=1e-15)
    np.testing.assert_allclose(p[t > T1 + 1e-9][0], TWO_FRUITS[0], atol=1e-12)
    assert np.all(qd[t < 0] == 0)  # before: the start state, exactly
    assert np.abs(qd[t > ref.duration_s]).max() < 1e-14  # after: Ruckig's end state (rounding)
    assert list(ref.label_at(np.array([0.1, T1 + 0.1, T1 + 0.4]))) == ["move", "dwell", "return"]
    assert np.max(junction_gaps(ref, arm)) < 1e-12


def test_shaped_move_keeps_limits_and_ends(arm):
    q0, q1 = inverse(arm, np.array(HOME)), inverse(arm, np.array(TWO_FRUITS[1]))
    z = np.zeros(3)
    base = JointMove(ruckig_pieces((q0, z, z), (q1, z, z), *LIMITS.as_arrays()), arm)
    sh = ShapedMove(base, (0.25, 0.5, 0.25), (0.0, 0.05, 0.1))
    assert sh.duration_s == pytest.approx(base.duration_s + 0.1)
    t = np.linspace(0, sh.duration_s, 5001)
    _, q, qd, qdd = sh.at(arm, t)
    np.testing.assert_allclose(q[-1], q1, atol=1e-12)
    assert np.all(LIMITS.usage(qd, qdd, sh.jerk(t)) <= 1 + 1e-9)
    moving = JointMove(ruckig_pieces((q0, z, z), (q1, z + 0.1, z), *LIMITS.as_arrays()), arm)
    with pytest.raises(ScenarioError, match="rest to rest"):
        ShapedMove(moving, (0.5, 0.5), (0.0, 0.05))


# --- lines ----------------------------------------------------------------------------------


def _line(arm):
    f = np.array(TWO_FRUITS[0])
    u = (f - HOME) / np.linalg.norm(f - HOME)
    return LineGeometry(arm, tuple(f - 0.05 * u), tuple(f))


def test_line_path_derivatives_are_the_derivatives_of_ik(arm):
    """q′, q″ against central differences of IK in s (step 1e-5 m: O(h²) ≈ 1e-10 rad/m² …),
    and the interpolated table against the direct values (1e-8 of the values)."""
    line = _line(arm)
    s = np.linspace(0.002, line.length_m - 0.002, 41)
    h = 1e-5
    q, q1, q2, q3 = line.derivatives(s)
    np.testing.assert_allclose(q, line.joint_at(s), atol=1e-14)
    np.testing.assert_allclose(
        q1, (line.joint_at(s + h) - line.joint_at(s - h)) / (2 * h), rtol=1e-8
    )
    _, q1p, _, _ = line.derivatives(s + h)
    _, q1m, _, _ = line.derivatives(s - h)
    np.testing.assert_allclose(q2, (q1p - q1m) / (2 * h), rtol=1e-6, atol=1e-9)
    for direct, table in zip((q1, q2, q3), line.path_derivatives(s), strict=True):
        assert np.max(np.abs(direct - table)) <= 1e-7 * np.max(np.abs(direct))


@pytest.mark.parametrize("entry", [0.0, 0.4])
def test_a_timed_line_reaches_a_joint_limit_and_no_faster_time_scaling_keeps_them(arm, entry):
    line = _line(arm)
    ref, _ = time_line(line, LIMITS, entry, period_s=PERIOD_S)
    pieces = ref.path.profile.pieces
    use = line_usage(line, pieces, LIMITS)
    assert np.all(use <= 1 + 1e-9)
    assert use.max() > 0.98  # bisected to the edge, then rounded up to a whole period
    assert np.max(line_usage(line, pieces.time_scaled(1 / 0.99), LIMITS)) > 1
    s, sd, _ = ref.path.profile.evaluate(np.array([0.0, ref.duration_s]))
    assert sd[0] == pytest.approx(entry) and sd[1] == pytest.approx(0, abs=1e-12)
    assert s[1] == pytest.approx(line.length_m, rel=1e-12)


# --- tasks ----------------------------------------------------------------------------------


def test_default_limits_are_variant_iii_s_largest_joint_acceleration_and_jerk(arm):
    """Recomputed independently: np.gradient of θ̈ on a fine grid of each smooth piece of
    variant III (sine profile); 1e-5 relative covers the grid's O(h²) error at h = 5e-6 s."""
    from agrosim.scenario import variant

    lim = default_limits(arm.geometry())
    ref = variant("III", profile="sine").motion
    edges = (0.0, *ref.breakpoints_s)
    acc, jerk = np.zeros(3), np.zeros(3)
    for lo, hi in itertools.pairwise(edges):
        t = np.linspace(lo + 1e-6, hi - 1e-6, 80001)
        _, _, _, qdd = ref.at(arm, t)
        acc = np.maximum(acc, np.abs(qdd).max(axis=0))
        jerk = np.maximum(jerk, np.abs(np.gradient(qdd, t, axis=0))[2:-2].max(axis=0))
    assert lim.speed_rad_per_s == (choices.JOINT_SPEED_LIMIT_RAD_S,) * 3
    np.testing.assert_allclose(lim.acceleration_rad_per_s2, acc, rtol=1e-5)
    np.testing.assert_allclose(lim.jerk_rad_per_s3, jerk, rtol=1e-5)


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"fruits_m": ((3.0, 0.0, 1.0),)}, "fruit 1: point (3, 0, 1) m is 3 m from the shoulder"),
        (
            {"fruits_m": ((0.5, 1.0, 1.0), (0.0005, 0.0, 1.5))},
            "fruit 2: point (0.0005, 0, 1.5) m is 0.0005 m from the base axis",
        ),
        ({"home_m": (2.0, 0.0, 1.0)}, "the home point: point (2, 0, 1) m is 2 m from the shoulder"),
        (
            {"fruits_m": ((0.3, 5e-4, 1.5),), "home_m": (-0.3, 5e-4, 1.5), "approach_m": 0.3},
            "fruit 1's approach start: point (0, 0.0005, 1.5) m is 0.0005 m from the base axis",
        ),
        (
            {"fruits_m": ((0.5, 3e-4, 1.0),), "home_m": (-0.5, 3e-4, 1.0), "approach_m": 0.6},
            "fruit 1's approach line from (-0.1, 0.0003, 1) to (0.5, 0.0003, 1) m: the path "
            "passes 0.0003 m from the base axis",
        ),
    ],
)
def test_task_points_the_arm_cannot_follow_are_refused_by_name(arm, kwargs, needle):
    base = {"home_m": HOME, "fruits_m": TWO_FRUITS, "dwell_s": 0.2, "tolerance_m": 2e-3}
    task = PickTask(**{**base, **kwargs})
    with pytest.raises(WorkspaceError, match=re.escape(needle)):
        task.check(arm)


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"dwell_s": 0}, "dwell_s = 0 s is not allowed"),
        ({"tolerance_m": -1e-3}, "tolerance_m = -0.001 m is not allowed"),
        ({"approach_m": float("nan")}, "approach_m = nan m is not allowed"),
        ({"fruits_m": ()}, r"fruits_m = \(\) must be a list of at least one point"),
        ({"fruits_m": ((1, 2),)}, r"fruits_m\[1\] = \(1, 2\) must be 3 numbers"),
        ({"fruits_m": (HOME,)}, "fruit 1 at .* is 0 m from the home point"),
        ({"approach_m": 5.0}, "approach_m = 5 m is longer than fruit 1's distance"),
        ({"branch": "sideways"}, "branch = 'sideways' is unknown; use one of up, down"),
        ({"joint_speed_rad_per_s": 0}, "joint_speed_rad_per_s = 0 rad/s is not allowed"),
        ({"joint_jerk_rad_per_s3": [1, 2]}, "joint_jerk_rad_per_s3 = .* must be a number or"),
        ({"dwell_s": True}, "dwell_s = True must be a number"),
    ],
)
def test_bad_task_values_are_one_line_naming_the_value(kwargs, needle):
    base = {"home_m": HOME, "fruits_m": TWO_FRUITS, "dwell_s": 0.2, "tolerance_m": 2e-3}
    with pytest.raises(ScenarioError, match=needle):
        PickTask(**{**base, **kwargs})


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[task]\nhome_m = [0.6, 0.4, 0.6]\n", "needs fruits_m, dwell_s, tolerance_m"),
        ("home_m = 1\n", "unknown key.s. home_m; allowed: limits, task"),
        ("[task]\nfoo = 1\n", r"\[task\] has unknown key\(s\) foo"),
        ("[limits]\njoint_speed_rad_per_s = 1\n", "a \\[task\\] table with"),
        ("[task\n", "is not valid TOML"),
        (
            "[task]\nhome_m = [0.6, 0.4, 0.6]\nfruits_m = [[0, 1.2, 1]]\ndwell_s = 0.2\n"
            "tolerance_m = 0.002\n[limits]\njoint_snap = 1\n",
            r"\[limits\] has unknown key\(s\) joint_snap",
        ),
    ],
)
def test_bad_task_files_say_which_file_and_key(tmp_path, text, needle):
    f = tmp_path / "t.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError, match=needle) as info:
        load_task(f)
    assert "\n" not in str(info.value)


def test_task_file_limits_fill_in_the_defaults(tmp_path, arm):
    f = tmp_path / "t.toml"
    f.write_text(
        "[task]\nhome_m = [0.6, 0.4, 0.6]\nfruits_m = [[0, 1.2, 1]]\ndwell_s = 0.2\n"
        "tolerance_m = 0.002\n[limits]\njoint_speed_rad_per_s = [1, 2, 3]\n"
    )
    task = load_task(f)
    lim = task.limits_for(arm)
    assert lim.speed_rad_per_s == (1.0, 2.0, 3.0)
    assert lim.jerk_rad_per_s3 == default_limits(arm.geometry()).jerk_rad_per_s3
    assert task.default_limit_keys == ("joint_acceleration_rad_per_s2", "joint_jerk_rad_per_s3")


def test_canopy_is_seeded_reachable_and_in_the_wall(arm):
    a, b = canopy_fruits(), canopy_fruits()
    assert a == b and len(a) == choices.CANOPY_FRUITS
    assert canopy_fruits(seed=choices.CANOPY_SEED + 1) != a
    pts = np.array(a)
    for k, (lo, hi) in enumerate(choices.CANOPY_WALL_M):
        assert np.all((pts[:, k] >= lo) & (pts[:, k] <= hi))
    PickTask(choices.CYCLE_HOME_M, a, 0.2, 2e-3, choices.CYCLE_APPROACH_M).check(arm)


# --- the planners ---------------------------------------------------------------------------

HAND = {"v": 1.0, "a": 4.0, "j": 40.0, "dwell": 0.25}
"""A one-fruit task whose timing a person can check: home and fruit at the same reach and height,
a quarter turn apart about the base, so that only θ1 moves, by D = π/2."""


def _hand_task() -> PickTask:
    return PickTask(
        (1.2, 0.0, 1.3),
        ((0.0, 1.2, 1.3),),
        HAND["dwell"],
        2e-3,
        joint_speed_rad_per_s=HAND["v"],
        joint_acceleration_rad_per_s2=HAND["a"],
        joint_jerk_rad_per_s3=HAND["j"],
    )


def test_one_fruit_cycle_has_the_timing_worked_out_by_hand(rk4):
    """θ1 turns D = π/2 out and back, every other joint still. With v = 1 rad/s, a = 4 rad/s²,
    j = 40 rad/s³ both v and a are reached (D ≥ v(v/a + a/j) = 0.35, v ≥ a²/j = 0.4), so each
    leg is the seven-phase S-curve of T = D/v + v/a + a/j = 1.92080 s, on the 1 ms control
    grid 1.921 s; agrosim's cycle is T + dwell + T = 4.092 s, without any wait. The baseline's
    is the same plus the wait it measured."""
    ctx = cycle_context(_hand_task(), Scenario())
    leg = (
        math.ceil(
            (math.pi / 2 / HAND["v"] + HAND["v"] / HAND["a"] + HAND["a"] / HAND["j"]) / PERIOD_S
        )
        * PERIOD_S
    )
    a = plan_agrosim(ctx, engine=rk4)
    assert leg == pytest.approx(1.921, abs=1e-12)
    assert a.duration_s == pytest.approx(2 * leg + HAND["dwell"], abs=1e-9)
    timing = a.parts[0].timing()
    assert timing["move_time_s"] == pytest.approx(leg, abs=1e-9)
    assert timing["return_time_s"] == pytest.approx(leg, abs=1e-9)
    assert timing["settle_time_s"] == 0.0
    moves = a.parts[0].segments[0]
    _, q, _, _ = moves.at(ctx.arm, np.linspace(0, leg, 101))
    assert np.ptp(q[:, 1:], axis=0).max() < 1e-12  # only θ1 moves
    b = plan_baseline(ctx, engine=rk4)
    settle = b.parts[0].timing()["settle_time_s"]
    assert b.duration_s == pytest.approx(2 * leg + HAND["dwell"] + settle, abs=1e-9)
    assert settle == pytest.approx(round(settle / PERIOD_S) * PERIOD_S, abs=1e-12)
    assert a.details["tolerance_met"] and b.details["tolerance_met"]


@pytest.fixture(scope="module")
def two_fruit_plans(rk4):
    task = PickTask(HOME, TWO_FRUITS, 0.25, 2e-3, 0.05)
    ctx = cycle_context(task, Scenario())
    return ctx, plan_agrosim(ctx, engine=rk4), plan_baseline(ctx, engine=rk4)


def _usage_of(seg, arm, t):
    if isinstance(seg, Reference):
        raise AssertionError
    _, _, qd, qdd = seg.at(arm, t)
    return qd, qdd, seg.jerk(t)


def test_agrosim_plan_is_at_a_local_optimum(two_fruit_plans, rk4):
    """Shortening any segment breaks a limit or the task: each joint move and each line,
    time-compressed by 1 %, commands a joint beyond its speed, acceleration or jerk limit; each
    dwell lasts exactly dwell_s. (agrosim's plan has no waits; the baseline's are tested below.)"""
    ctx, a, _ = two_fruit_plans
    for part in a.parts:
        for seg, role in zip(part.segments, part.roles, strict=True):
            if role == "dwell":
                assert seg.duration_s == pytest.approx(ctx.task.dwell_s, abs=1e-12)
            elif role == "line":
                line = LineGeometry(ctx.arm, seg.path.start_m, seg.path.end_m, ctx.task.branch)
                pcs = seg.path.profile.pieces
                assert np.all(line_usage(line, pcs, ctx.limits) <= 1 + 1e-9)
                assert np.max(line_usage(line, pcs.time_scaled(1 / 0.99), ctx.limits)) > 1
            else:
                assert role in ("move", "return") and isinstance(seg, JointMove)
                t = np.linspace(0, seg.duration_s, 4001)
                assert np.all(ctx.limits.usage(*_usage_of(seg, ctx.arm, t)) <= 1 + 1e-9)
                fast = JointMove(seg.pieces.time_scaled(1 / 0.99), ctx.arm)
                assert np.max(ctx.limits.usage(*_usage_of(fast, ctx.arm, t * 0.99))) > 1
    assert a.details["tolerance_met"]
    assert np.max(junction_gaps(a.reference, ctx.arm)[:, 1:]) < 1e-9  # q, q̇, q̈ continuous


def test_baseline_waits_are_as_short_as_the_tolerance_allows(two_fruit_plans, rk4):
    """Every measured wait of the baseline, one control period shorter, breaks the tolerance in
    its window; its lines, one period faster, too."""
    ctx, _, b = two_fruit_plans
    tol = ctx.task.tolerance_m
    checked = 0
    for i, part in enumerate(b.parts):
        for k, role in enumerate(part.roles):
            seg = part.segments[k]
            if role in ("wait", "settle") and seg.duration_s > PERIOD_S / 2:
                shorter = Hold(seg.q_rad, seg.duration_s - PERIOD_S, ctx.arm)
                plan = b.with_part(i, part.replaced(role, shorter))
                r = rk4.simulate(plan.build())
                worst = window_maxima(r, [w for w in plan.windows() if w.fruit == i])
                assert worst.max() > tol
                checked += 1
            if role == "line" and seg.duration_s > PERIOD_S * 1.5 + 0.2:
                line = LineGeometry(ctx.arm, seg.path.start_m, seg.path.end_m, ctx.task.branch)
                n = round(seg.duration_s / PERIOD_S)
                faster, _ = time_line(line, ctx.limits, 0.0, periods=n - 1, period_s=PERIOD_S)
                plan = b.with_part(i, part.replaced("line", faster))
                r = rk4.simulate(plan.build())
                worst = window_maxima(r, [w for w in plan.windows() if w.fruit == i])
                assert worst.max() > tol
                checked += 1
    assert checked >= 2


def test_agrosim_is_shorter_and_both_hold_the_tolerance_on_mujoco(two_fruit_plans):
    from agrosim.engines import get

    ctx, a, b = two_fruit_plans
    assert a.duration_s < b.duration_s
    for plan in (a, b):
        r = get("mujoco").simulate(plan.build())
        assert np.all(window_maxima(r, plan.windows()) <= ctx.task.tolerance_m)


def test_shaped_agrosim_plan_runs_and_holds_the_tolerance(rk4):
    ctx = cycle_context(PickTask(HOME, TWO_FRUITS[:1], 0.2, 2e-3, 0.05), Scenario())
    plan = plan_agrosim(ctx, AgrosimOptions(shaper="zvd"), rk4)
    assert [s["name"] for s in plan.details["shapers"]] == ["ZVD"] * 3
    assert plan.details["tolerance_met"]
    assert any(isinstance(s, ShapedMove) for s in plan.parts[0].segments)


def _decaying_result(e0_m: float, rate_per_s: float, t_end: float):
    """A result whose ‖Δp‖ is e0 e^(−rate t) along x, on the engines' 1 ms grid."""
    from agrosim.engines.base import SimulationResult

    t = choices.SAMPLE_PERIOD_S * np.arange(round(t_end / choices.SAMPLE_PERIOD_S) + 1)
    p_cmd = np.zeros((t.size, 3))
    p = p_cmd.copy()
    p[:, 0] = e0_m * np.exp(-rate_per_s * t)
    q = np.zeros((t.size, 3))
    return SimulationResult("test", Scenario(), t_end, t, p_cmd, p, q, q)


def test_settle_time_is_the_first_sample_after_the_last_one_outside():
    """‖Δp‖ = 10 mm e^(−10 t): within 2 mm from t* = ln(5)/10 = 0.16094 s, so the first sample
    inside is at 0.161 s; from 0.05 s on the wait is 0.111 s; a window after it holds."""
    from agrosim.studies.cycle_plan import Window

    r = _decaying_result(10e-3, 10.0, 1.0)
    assert settle_time(r, 0.0, 1.0, 2e-3) == pytest.approx(0.161, abs=1e-12)
    assert settle_time(r, 0.05, 1.0, 2e-3) == pytest.approx(0.111, abs=1e-12)
    assert settle_time(r, 0.5, 1.0, 2e-3) == 0.0
    w = [Window(0, "dwell", 0.161, 0.4), Window(0, "dwell", 0.16, 0.4)]
    np.testing.assert_allclose(
        window_maxima(r, w), [10e-3 * np.exp(-1.61), 10e-3 * np.exp(-1.6)], rtol=1e-12
    )
    with pytest.raises(SimulationError, match="does not settle"):
        settle_time(r, 0.0, 0.1, 2e-3)


def test_a_plan_mujoco_finds_outside_the_tolerance_is_repaired_on_mujoco(two_fruit_plans):
    """The cycle time reported is one MuJoCo holds: a baseline plan with one measured wait cut
    by a period breaks the tolerance on MuJoCo, and the study repairs it there."""
    from agrosim.studies.cycle import _judged, check_plan

    ctx, _, b = two_fruit_plans
    i, k = next(
        (i, k)
        for i, part in enumerate(b.parts)
        for k, role in enumerate(part.roles)
        if role in ("wait", "settle") and part.segments[k].duration_s > PERIOD_S / 2
    )
    part = b.parts[i]
    seg = part.segments[k]
    cut = b.with_part(
        i, part.replaced(part.roles[k], Hold(seg.q_rad, seg.duration_s - PERIOD_S, ctx.arm))
    )
    check = check_plan(cut, ctx.model)
    assert not check.tolerance_met("mujoco")
    fixed = _judged(ctx, check, None, None)
    assert fixed.tolerance_met("mujoco") and fixed.plan.details["repaired_on"] == "mujoco"
    assert fixed.plan.duration_s >= cut.duration_s + PERIOD_S / 2

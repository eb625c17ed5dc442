"""agrosim's pick-cycle planner: compliance-aware, under the baseline's joint limits.

The drive is commanded with the model-based feedforward (:mod:`agrosim.control.compensation`,
the compliant joints inverted with Pinocchio's ``rnea``) of jerk-limited motions, so the link
follows the reference and no wait is needed; each approach line is entered at speed (its entry
speed optimised by a bounded scalar search) and the return leg passes through the home point
without stopping (its joint velocity there optimised, Nelder–Mead), since no tolerance applies
there. Optionally every motion is input-shaped instead (``shaper``: moves and lines from rest to
rest, the impulses designed on the linearised modes at each segment's end pose — the paper
drive's, :func:`agrosim.physics.modes.paper_drive_modes`, or a two-inertia drive's, links and
motors, :func:`~agrosim.physics.modes.two_inertia_modes`). The plan is then simulated whole (the
batched analytic engine) and wherever a window breaks the tolerance that fruit is re-planned with
the measured waits and line of the baseline's procedure (:mod:`agrosim.studies.cycle_baseline`),
keeping agrosim's command — so its cycle time, too, rests on the simulated error.

With a two-inertia drive the feedforward is that drive's exact inversion
(:mod:`agrosim.control.motor`) along the cycle's segments, which give their joints' derivatives
up to the jerk (Ruckig's constant-jerk pieces); it needs transmission damping c_t > 0 (without
it the inversion needs the fourth derivative, which those pieces make unbounded).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize, minimize_scalar

from agrosim import choices
from agrosim.choices import CompensationName, ShaperName
from agrosim.control.compensation import effective_drive
from agrosim.control.schedule import shape_reference
from agrosim.control.shaping import design_shaper
from agrosim.errors import AgrosimError
from agrosim.physics.modes import Mode, paper_drive_modes, two_inertia_modes
from agrosim.scenario.path import Reference
from agrosim.scenario.segments import JointMove, ShapedMove
from agrosim.scenario.timing import joint_move, time_line
from agrosim.studies.cycle_baseline import Progress, repair, replace_time
from agrosim.studies.cycle_plan import (
    PERIOD_S,
    ZERO,
    CycleContext,
    CyclePlan,
    FruitPart,
    rest_state,
)

Array = NDArray[np.float64]
AGROSIM = choices.PLANNERS[0]
ENTRY_SPEED_XTOL_MPS = 1e-3
"""Tolerance of the search for the approach line's entry speed [m/s]."""
HOME_VELOCITY_XTOL_RAD_S = 1e-3
"""Tolerance of the search for the joint velocity when passing home [rad/s]."""
HOME_VELOCITY_MAX_EVALS = 150
"""Evaluations allowed to that search (two Ruckig motions each)."""
INFEASIBLE_S = 1e3
"""What an infeasible candidate costs in the searches [s]."""


@dataclass(frozen=True)
class AgrosimOptions:
    """How agrosim's planner commands and times the cycle."""

    compensation: CompensationName = "feedforward"
    """The drive command (:data:`agrosim.choices.COMPENSATION`)."""
    shaper: ShaperName = "none"
    """Input-shape every move and line from rest to rest with this shaper (``none``: no)."""
    line_entry: bool = True
    """Enter the approach line at speed (else from rest)."""
    blend_home: bool = True
    """Pass through home without stopping (else stop there)."""

    def __post_init__(self) -> None:
        choices.COMPENSATION.check(self.compensation)
        choices.SHAPER.check(self.shaper)

    def to_dict(self) -> dict[str, Any]:
        """The options, JSON-ready."""
        return {
            "compensation": self.compensation,
            "shaper": self.shaper,
            "line_entry": self.line_entry,
            "blend_home": self.blend_home,
        }


def _approach(
    ctx: CycleContext, i: int, start: tuple[Array, Array, Array], entry_mps: float
) -> tuple[JointMove, Reference | None]:
    """Fruit ``i``'s joint move from ``start`` and its line entered at ``entry_mps``."""
    line = ctx.lines[i]
    if line is None:
        return ctx.move(start, rest_state(ctx.q_fruits[i])), None
    ref, _ = time_line(line, ctx.limits, entry_mps, period_s=PERIOD_S)
    return ctx.move(start, line.entry_state(entry_mps)), ref


def _entry_speed(ctx: CycleContext, i: int) -> float:
    """The entry speed of fruit ``i``'s line that makes move (from rest at home) + line shortest."""
    line = ctx.lines[i]
    assert line is not None
    start = rest_state(ctx.q_home)

    def cost(v: float, period: float | None = None) -> float:
        try:
            ref, _ = time_line(line, ctx.limits, v, period_s=period)
            move = joint_move(ctx.arm, start, line.entry_state(v), ctx.limits, period)
        except AgrosimError:
            return INFEASIBLE_S
        return move.duration_s + ref.duration_s

    # The fastest entry from which the line can still stop within the limits, bisected: above
    # it every candidate is infeasible, which a bounded search cannot work with.
    lo, top = 0.0, float(line.base_limits(ctx.limits)[0])
    while top - lo > ENTRY_SPEED_XTOL_MPS:
        mid = 0.5 * (lo + top)
        try:
            time_line(line, ctx.limits, mid)
            lo = mid
        except AgrosimError:
            top = mid
    top = lo
    best = minimize_scalar(
        cost, bounds=(0.0, top), method="bounded", options={"xatol": ENTRY_SPEED_XTOL_MPS}
    )
    v = float(best.x)
    return v if cost(v, PERIOD_S) < cost(0.0, PERIOD_S) else 0.0  # as the plan will time it


def _home_velocity(ctx: CycleContext, q_from: Array, target: tuple[Array, Array, Array]) -> Array:
    """θ̇ at home making (fruit at rest → home) + (home → ``target``) shortest [rad/s]."""
    home = ctx.q_home

    def cost(v: Array, period: float | None = None) -> float:
        try:
            back = joint_move(ctx.arm, rest_state(q_from), (home, v, ZERO), ctx.limits, period)
            out = joint_move(ctx.arm, (home, v, ZERO), target, ctx.limits, period)
        except AgrosimError:
            return INFEASIBLE_S
        return back.duration_s + out.duration_s

    simplex = np.vstack([ZERO, 0.5 * np.eye(3)])
    res = minimize(
        cost,
        ZERO,
        method="Nelder-Mead",
        options={
            "xatol": HOME_VELOCITY_XTOL_RAD_S,
            "fatol": 1e-6,
            "maxfev": HOME_VELOCITY_MAX_EVALS,
            "initial_simplex": simplex,
        },
    )
    v = np.asarray(res.x, dtype=float)
    # Searched on continuous durations (smooth); kept only if it wins on the control period.
    return v if cost(v, PERIOD_S) < cost(ZERO, PERIOD_S) else ZERO.copy()


def _modes_at(ctx: CycleContext, q_end: Array) -> tuple[Mode, ...]:
    """The drive's modes at rest at ``q_end``: the paper drive's, or a two-inertia drive's."""
    scenario = ctx.scenario(choices.DEFAULT_COMPENSATION, "")
    two = scenario.two_inertia_plant
    if two is not None:
        return two_inertia_modes(ctx.arm, q_end, two.B, two.k, two.c_t, two.c_b, two.kp, two.kd)
    k, c = effective_drive(scenario, ctx.arm)
    return paper_drive_modes(ctx.arm, q_end, k, c)


def _shaped_parts(ctx: CycleContext, kind: ShaperName) -> tuple[list[FruitPart], list[Any]]:
    """Every motion from rest to rest, each input-shaped on its end pose's modes."""
    k, c = effective_drive(ctx.scenario(choices.DEFAULT_COMPENSATION, ""), ctx.arm)
    parts, shapers = [], []

    def shaped(move: JointMove) -> ShapedMove:
        q_end = move.pieces.end_state()[0]
        sh = design_shaper(kind, _modes_at(ctx, q_end))
        shapers.append({"name": sh.name, "delay_s": sh.delay_s})
        return ShapedMove(move, sh.amplitudes, sh.times_s)

    for i in range(ctx.n):
        segs: list[Any] = [shaped(ctx.move(rest_state(ctx.q_home), rest_state(ctx.target(i))))]
        roles = ["move"]
        line = ctx.lines[i]
        if line is not None:
            ref, _ = time_line(line, ctx.limits, 0.0, period_s=PERIOD_S)
            modes = _modes_at(ctx, ctx.q_fruits[i])  # the line's end pose, as the schedule's
            ref_sh, sh = shape_reference(ref, ctx.arm, k, c, kind, modes=modes)
            shapers.append({"name": sh.name, "delay_s": sh.delay_s})
            segs.append(ref_sh)
            roles.append("line")
        segs += [
            ctx.hold(ctx.q_fruits[i], ctx.task.dwell_s),
            shaped(ctx.move(rest_state(ctx.q_fruits[i]), rest_state(ctx.q_home))),
        ]
        roles += ["dwell", "return"]
        parts.append(FruitPart(tuple(segs), tuple(roles)))
    return parts, shapers


def plan_agrosim(
    ctx: CycleContext,
    options: AgrosimOptions | None = None,
    engine: Any = None,
    progress: Progress | None = None,
) -> CyclePlan:
    """The compliance-aware cycle of agrosim, its tolerance checked (and repaired) by simulation."""
    t0 = time.perf_counter()
    options = options if options is not None else AgrosimOptions()
    scenario = ctx.scenario(options.compensation, f"cycle ({AGROSIM})")
    details: dict[str, Any] = {"options": options.to_dict()}
    if options.shaper != choices.SHAPER.default:
        parts, shapers = _shaped_parts(ctx, options.shaper)
        details["shapers"] = shapers
    else:
        entry = []
        for i in range(ctx.n):
            if progress:
                progress(f"approach line entry speeds, fruit {i + 1}/{ctx.n}")
            line_entry = ctx.lines[i] is not None and options.line_entry
            entry.append(_entry_speed(ctx, i) if line_entry else 0.0)
        targets = []
        for i in range(ctx.n):
            line = ctx.lines[i]
            targets.append(
                line.entry_state(entry[i]) if line is not None else rest_state(ctx.q_fruits[i])
            )
        v_home = []
        for i in range(ctx.n):
            if progress:
                progress(f"passing home, fruit {i + 1}/{ctx.n}")
            blend = options.blend_home and i + 1 < ctx.n
            v_home.append(
                _home_velocity(ctx, ctx.q_fruits[i], targets[i + 1]) if blend else ZERO.copy()
            )
        parts = []
        for i in range(ctx.n):
            start = (ctx.q_home, v_home[i - 1], ZERO) if i else rest_state(ctx.q_home)
            move, line_ref = _approach(ctx, i, start, entry[i])
            segs: list[Any] = [move]
            roles = ["move"]
            if line_ref is not None:
                segs.append(line_ref)
                roles.append("line")
            back = ctx.move(rest_state(ctx.q_fruits[i]), (ctx.q_home, v_home[i], ZERO))
            segs += [ctx.hold(ctx.q_fruits[i], ctx.task.dwell_s), back]
            roles += ["dwell", "return"]
            parts.append(FruitPart(tuple(segs), tuple(roles)))
        details["line_entry_speed_mps"] = entry
        details["home_velocity_rad_per_s"] = [v.tolist() for v in v_home]
    plan = CyclePlan(AGROSIM, ctx.task, scenario, tuple(parts), 0.0, details)
    plan = repair(ctx, plan, engine, progress)
    return replace_time(plan, time.perf_counter() - t0)

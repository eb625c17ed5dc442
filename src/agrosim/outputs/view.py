"""MuJoCo's passive viewer playing a scenario in real time, path and trace drawn in the scene.

The simulation steps in this process exactly as the MuJoCo engine does (same model, same held
midpoint commands); the commanded line and the growing trace of P are user geoms of the
viewer's scene. The viewer is closed explicitly (under Xvfb, leaving it to the interpreter's exit
can crash the process).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np

from agrosim.errors import AgrosimError
from agrosim.outputs.render import LINE_RGBA, TRACE_RGBA, add_segment, scene_model
from agrosim.plan import Plan
from agrosim.scenario.budget import check_memory

FRAME_PERIOD_S = 1 / 60
"""Simulated time between viewer syncs (and trace points) [s]."""
STEP_BYTES = 1100
"""Memory per step of the precomputed controls [bytes]: 6 float64 held, the half-step command
grid they come from (kept and being built, :mod:`agrosim.control.command`)."""


def memory_bytes(end_time_s: float, timestep_s: float) -> float:
    """Estimated memory of viewing a run of ``end_time_s`` [s] at ``timestep_s`` [bytes]."""
    return (end_time_s / timestep_s + 1) * STEP_BYTES


def check(plan: Plan) -> float:
    """The viewer's step for ``plan`` (MuJoCo's, refined if the arm needs it), its memory checked.

    Raises:
        LimitError: the precomputed controls would exceed the memory limit.
    """
    from agrosim.engines.mujoco import MujocoEngine

    dt = MujocoEngine().step_for(plan).timestep_s
    end = plan.end_time_s  # the plan's: a shaper lengthens the motion
    check_memory(
        memory_bytes(end, dt), f"the viewer's controls ({end / dt:,.0f} steps of {dt:g} s)"
    )
    return dt


def check_display() -> None:
    """Raise, before anything is simulated, if no window can be opened here.

    Raises:
        AgrosimError: no ``DISPLAY`` (or Wayland) is set, or GLFW cannot open the one set.
    """
    import os
    import warnings

    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise AgrosimError(
            "no display to open the viewer on; run it on a desktop, or under a "
            "virtual one: xvfb-run -a agrosim view ..."
        )
    import glfw

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ok = glfw.init()
    if not ok:
        why = "; ".join(str(w.message) for w in caught) or "GLFW could not be initialised"
        where = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        raise AgrosimError(
            f"cannot open the display {where!r} ({why}); check that it is running, or use a "
            "virtual one: xvfb-run -a agrosim view ..."
        )
    glfw.terminate()


@dataclass(frozen=True)
class ViewStats:
    """What a viewing session did."""

    steps: int
    """Simulation steps taken."""
    frames: int
    """Viewer syncs."""
    sim_time_s: float
    """Simulated time reached [s]."""


def view(
    plan: Plan, seconds: float | None = None, realtime: bool = True, loop: bool = False
) -> ViewStats:
    """Play ``plan`` in the passive viewer.

    It stops at the run's end, after ``seconds`` of wall time, or when the window is closed;
    ``loop`` restarts the run at its end instead.
    """
    import mujoco
    import mujoco.viewer

    from agrosim.engines.mujoco import initial_state, prepare_model, step_controls

    check_display()
    scenario = plan.scenario
    dt = check(plan)
    m = prepare_model(plan, dt, base=scene_model(plan))
    nstep = int(np.ceil(plan.end_time_s / dt))  # the plan's: a shaper lengthens the motion
    controls = step_controls(plan, dt, nstep)
    x0 = initial_state(m, plan.q0, controls[0])
    d = mujoco.MjData(m)
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "P")
    per_frame = max(1, round(FRAME_PERIOD_S / dt))
    steps = frames = 0
    start_wall = time.perf_counter()
    before = set(threading.enumerate())
    v = mujoco.viewer.launch_passive(m, d, show_left_ui=False, show_right_ui=False)
    ui_threads = [t for t in threading.enumerate() if t not in before]
    try:
        while True:
            mujoco.mj_setState(m, d, x0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
            mujoco.mj_forward(m, d)
            with v.lock():
                v.user_scn.ngeom = 0
                add_segment(v.user_scn, scenario.start_m, scenario.end_m, 0.012, LINE_RGBA)
            last_p = d.site_xpos[site].copy()
            run_wall = time.perf_counter()
            for i in range(nstep):
                d.ctrl[:] = controls[i]
                mujoco.mj_step(m, d)
                steps += 1
                if i % per_frame:
                    continue
                with v.lock():
                    add_segment(v.user_scn, last_p, d.site_xpos[site], 0.008, TRACE_RGBA)
                last_p = d.site_xpos[site].copy()
                v.sync()
                frames += 1
                if realtime:  # hold the wall clock to the simulated one
                    ahead = d.time - (time.perf_counter() - run_wall)
                    if ahead > 0:
                        time.sleep(ahead)
                if not v.is_running() or (
                    seconds is not None and time.perf_counter() - start_wall >= seconds
                ):
                    return ViewStats(steps, frames, float(d.time))
            if not loop:
                return ViewStats(steps, frames, float(d.time))
    finally:
        v.close()
        # The viewer's UI thread is a daemon: let it finish tearing down its OpenGL context
        # before the interpreter exits, which otherwise can crash the process under Xvfb.
        for t in ui_threads:
            t.join(timeout=10)

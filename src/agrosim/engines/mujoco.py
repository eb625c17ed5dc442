"""MuJoCo engine: the arm's MJCF model stepped with its actuators fed the planned command.

The paper's drive actuators receive θ_cmd (position actuators) and θ̇_cmd (velocity actuators,
for the ``relative`` damper reading); a two-inertia drive is the same file edited into rotors,
tendons and clamped motors (:mod:`agrosim.engines.mujoco_two_inertia`), whose position actuators
receive the setpoint that realises the PD loop and its feedforward.

How the controls follow the command between steps (``control_timing``):

* ``midpoint``: MuJoCo holds a control over a step, and the command at the step's middle makes
  the step's impulse second-order accurate (a command held from the step's start lags half a
  step, ~1 mm at variant III's speeds: ``start``). The paper drive's choice for continuous
  commands.
* ``mean``: the command's exact mean over the step, so that a command that *jumps* inside a step
  (a feedforward of the trapezoid's acceleration steps, of the S-curve's jerk steps) still gives
  the step its exact impulse: the held midpoint misses the part of the step after the jump, an
  error first order in the step (3.1 µm on variant III's feedforward), the mean leaves second order
  (0.1 µm). Either drive's choice when the command jumps.
* ``cubic``: MuJoCo 4's control history (``nsample``, ``interp = cubic``, ``delay``) read at every
  RK4 stage's own time, a Catmull–Rom cubic through the command's node values: third order. The
  two-inertia drive's choice for continuous commands, whose stiff motor loop amplifies a held
  control's O(h²) error (28 µm at 0.25 ms on variant III; 0.028 µm with the history).
* ``auto`` (default): the choice named above for the plan's drive and command.

One case or many, every step runs in one multithreaded ``mujoco.rollout`` call with
precomputed controls (cases that differ in drives or payload are separate ``MjModel`` copies
edited in place, same size signature); P is read from the ``framepos`` sensor of site ``P``.

The step is checked against the fastest mode of each plan (:mod:`agrosim.engines.stepping`; for a
two-inertia drive, of links and motors together): the default 0.25 ms is refined where the plant
needs it, a step the user gave is refused if it is too large. Before anything is allocated the
run's memory is estimated and checked (:mod:`agrosim.scenario.budget`).
"""

from __future__ import annotations

import copy
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import mujoco
import numpy as np
from mujoco import rollout

from agrosim import choices
from agrosim.choices import ControlTiming, Integrator
from agrosim.control.command import held_bytes, sampling_bytes
from agrosim.engines import mujoco_two_inertia as mj2
from agrosim.engines.base import (
    BatchResult,
    Case,
    DriveSeries,
    EngineBase,
    SimulationResult,
    run_interruptible,
    worker_running,
)
from agrosim.engines.sampling import sample_times, steps_per_sample
from agrosim.engines.stepping import Step, choose_step
from agrosim.errors import ScenarioError, SimulationError
from agrosim.model import ArmParameters, compiled
from agrosim.model.files import resolve
from agrosim.physics.drives import configure_mujoco
from agrosim.physics.two_inertia import unclipped_motor_torque
from agrosim.plan import Outline, Plan, as_outline, as_plan
from agrosim.scenario.budget import (
    FLOAT_BYTES,
    available_cores,
    check_memory,
    check_threads,
    format_count,
)

FORCE_AT_LIMIT = 1e-12
"""A motor force within this fraction of τ_max is clipped (MuJoCo's clamp returns τ_max)."""
SAMPLE_OUT_BYTES = 800
"""Memory per output sample of one case's time series [bytes]: the result's 13 float64, the
commanded P and angles sampled there (:data:`~agrosim.control.command.SAMPLE_BYTES`) and the
summary's temporaries."""
DRIVE_SAMPLE_BYTES = 1200
"""More memory per output sample of a two-inertia case's time series [bytes]: its motor states,
the command's 9 channels, the unclipped torque and the drive report's series."""
BATCH_SAMPLE_BYTES = 160
"""Memory per output sample per case of a batch's maxima [bytes]: the commanded P and five
(…, 3) float64 temporaries of the error."""


def default_threads() -> int:
    """One rollout thread per core this process may use."""
    return available_cores()


@dataclass
class MujocoEngine(EngineBase):
    """MuJoCo stepping the model file; one ``rollout`` call per batch."""

    name: ClassVar[str] = "mujoco"
    timestep_s: float | None = None
    """Integration step [s]; ``None``: :data:`~agrosim.choices.MUJOCO_TIMESTEP_S`, refined for
    a plan whose fastest mode needs it. A step given here is checked and never changed."""
    integrator: Integrator = choices.DEFAULT_INTEGRATOR
    """MuJoCo integrator."""
    sample_period_s: float = choices.SAMPLE_PERIOD_S
    """Output spacing [s], a whole multiple of the step."""
    control_timing: ControlTiming = choices.DEFAULT_CONTROL_TIMING
    """How the controls follow the command within a step (module doc); ``auto``: the drive's
    and the command's own choice."""
    nthread: int | None = None
    """Rollout threads (default one per core; at most the cores this process may use)."""
    check_step: bool = True
    """Check (or, by default, choose) the step against each plan's fastest mode. ``False``
    integrates with the step as given, for studies of what a too-large step does."""
    _pool: rollout.Rollout | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        choices.INTEGRATOR.check(self.integrator)
        choices.CONTROL_TIMING.check(self.control_timing)
        steps_per_sample(self.sample_period_s, self.default_step_s)
        if self.nthread is not None:
            check_threads(self.nthread, "rollout threads")

    @property
    def default_step_s(self) -> float:
        """The step given, or the engine's default [s]."""
        return self.timestep_s if self.timestep_s is not None else choices.MUJOCO_TIMESTEP_S

    def describe(self, timestep_s: float | None = None) -> str:
        """One line naming the method and its step (``timestep_s``, else the default)."""
        step = timestep_s if timestep_s is not None else self.default_step_s
        return f"{self.integrator}, step {step * 1e3:.4g} ms"

    def step_for(self, case: Case | Outline) -> Step:
        """The step this engine takes for ``case`` (:func:`~agrosim.engines.stepping.choose_step`).

        Raises:
            LimitError: the step given is too large for the plan's fastest mode.
        """
        plan = as_outline(case)
        rate = (
            choices.MUJOCO_RK4_MAX_STEP_RATE
            if self.integrator == "RK4"
            else choices.MUJOCO_FIRST_ORDER_MAX_STEP_RATE
        )
        if not self.check_step:
            return Step(self.default_step_s, self.default_step_s, 0.0, rate)
        return choose_step(
            plan,
            self.timestep_s,
            choices.MUJOCO_TIMESTEP_S,
            rate,
            self.sample_period_s,
            f"MuJoCo's {self.integrator}",
        )

    @property
    def threads(self) -> int:
        """The number of rollout threads."""
        return self.nthread if self.nthread is not None else default_threads()

    def pool(self) -> rollout.Rollout:
        """The engine's persistent rollout thread pool (started on first use)."""
        if self._pool is None:
            self._pool = rollout.Rollout(nthread=self.threads)
        return self._pool

    def close(self) -> None:  # noqa: D102
        if self._pool is not None and not worker_running():  # an interrupted rollout may still
            self._pool.close()  # use the pool: closing it under it would crash the process
            self._pool = None

    def check(self, case: Case) -> Step:  # noqa: D102
        plan = as_plan(case)
        step = self.step_for(plan)
        self._check_memory([plan], step.timestep_s, single=True)
        return step

    def control_scheme(self, plan: Plan) -> str:
        """The control timing this engine uses for ``plan`` (``auto`` resolved; module doc)."""
        if self.control_timing != "auto":
            return self.control_timing
        if not plan.command.continuous:
            return "mean"
        return "midpoint" if plan.two_inertia is None else "cubic"

    def simulate(self, case: Case) -> SimulationResult:
        """Simulate one case; returns its time series."""
        plan = as_plan(case)
        step = self.step_for(plan)
        run = self._run([plan], step.timestep_s, single=True)
        stride = run.stride
        t_out = run.t_samples
        q_adr = run.link_qpos
        states = np.vstack([run.state0[0:1], run.state[0, stride - 1 : run.nstep - 1 : stride]])
        q = states[:, 1 + q_adr]
        p = run.sensordata[0, ::stride, :3].copy()  # not a view: the step buffers can go
        values = plan.command.values(t_out)
        settings = {
            "integrator": self.integrator,
            "timestep_s": step.timestep_s,
            "timestep_refined": step.refined,
            "sample_period_s": self.sample_period_s,
            "control_timing": run.schemes[0],
            **plan.drive_settings(),
            "mujoco_version": mujoco.__version__,
        }
        series = None
        drive = plan.two_inertia
        if drive is not None:
            nq = run.nq
            theta = states[:, 1 + run.motor_qpos]
            y = np.concatenate(
                [q, theta, states[:, 1 + nq + run.link_dof], states[:, 1 + nq + run.motor_dof]],
                axis=-1,
            )
            u = unclipped_motor_torque(drive, y, values)
            tau_m = run.sensordata[0, ::stride, 3:6].copy()
            series = DriveSeries(
                theta,
                y[:, 9:12],
                u,
                tau_m,
                drive.tau_max,
                drive.speed_max,
                _saturated_time(run, 0, plan),
            )
        return SimulationResult(
            self.name,
            plan.scenario,
            plan.duration_s,
            t_out,
            plan.p_cmd(t_out),
            p,
            values[:, 0:3],
            q,
            settings,
            series,
        )

    def simulate_batch(self, cases: Sequence[Case]) -> BatchResult:
        """Simulate every case, one ``rollout`` call per step size and drive model; the maxima.

        Cases whose fastest mode needs a finer step than the default run in a call of their
        own, so every case's numbers are those of its own single run.
        """
        plans = [as_plan(c) for c in cases]
        groups: dict[tuple[float, bool], list[int]] = {}
        for i, p in enumerate(plans):
            key = (self.step_for(p).timestep_s, p.two_inertia is not None)
            groups.setdefault(key, []).append(i)
        parts = [(idx, self._batch([plans[i] for i in idx], dt)) for (dt, _), idx in groups.items()]
        return BatchResult.merge(parts, len(plans))

    def _batch(self, plans: list[Plan], dt: float) -> BatchResult:
        run = self._run(plans, dt, single=False)
        B = len(plans)
        ends = np.array([p.end_time_s for p in plans])
        T = np.array([p.duration_s for p in plans])
        t = run.t_samples
        p_cmd = np.stack([p.p_cmd(t) for p in plans])
        e = run.sensordata[:, :: run.stride, :3] - p_cmd
        in_motion = t[None, :] <= T[:, None] + 1e-12
        in_run = t[None, :] <= ends[:, None] + 1e-12
        abs_e = np.abs(e)
        motion = np.where(in_motion[..., None], abs_e, 0.0).max(axis=1)
        total = np.where(in_run[..., None], abs_e, 0.0).max(axis=1)
        last = np.floor(ends / self.sample_period_s + 1e-9).astype(int)
        final = e[np.arange(B), last]
        norm = np.where(in_motion, np.linalg.norm(e, axis=-1), 0.0).max(axis=1)
        if plans[0].two_inertia is None:
            return BatchResult(T, motion, total, final, norm)
        force = np.abs(run.sensordata[:, :: run.stride, 3:6])
        peak_torque = np.where(in_motion[..., None], force, 0.0).max(axis=1)
        nq = run.nq
        states = np.concatenate(
            [run.state0[:, None], run.state[:, run.stride - 1 : run.nstep - 1 : run.stride]],
            axis=1,
        )
        speed = np.abs(states[:, :, 1 + nq + run.motor_dof])
        peak_speed = np.where(in_motion[..., None], speed, 0.0).max(axis=1)
        sat = np.array([_saturated_time(run, i, p) for i, p in enumerate(plans)]) / T[:, None]
        return BatchResult(T, motion, total, final, norm, peak_torque, sat, peak_speed)

    def scheme_for(self, plan: Outline) -> str:
        """The control scheme of ``plan`` (:meth:`control_scheme`), or for an outline the costliest.

        An outline has no command yet: ``cubic`` for a two-inertia drive, else ``mean``.
        """
        if isinstance(plan, Plan):
            return self.control_scheme(plan)
        if self.control_timing != "auto":
            return self.control_timing
        return "mean" if plan.two_inertia is None else "cubic"

    def memory_bytes(
        self, plans: Sequence[Outline], timestep_s: float, single: bool
    ) -> tuple[float, int, int]:
        """(estimated peak memory [bytes], steps, samples) of one rollout call over ``plans``.

        Per case and step: the controls (6 float64 for the paper's drive, 3 for the motors of a
        two-inertia drive), MuJoCo's full physics state and the sensor readings of the model
        simulated, and the command's table each case keeps (its channels, :func:`~agrosim.
        control.command.held_bytes`); the block being sampled and a case's controls while they
        are built; then the outputs per sample (tests/test_budget.py checks the estimate against
        ``tracemalloc``).
        """
        stride = steps_per_sample(self.sample_period_s, timestep_s)
        end = max(p.end_time_s for p in plans)
        nsample = math.floor(end / self.sample_period_s + 1e-9) + 1
        nstep = (nsample - 1) * stride + 1
        first = plans[0]
        scheme = self.scheme_for(first)
        drive = first.two_inertia
        m = (
            mj2.compiled(first.model_file)
            if drive is not None
            else _paper_model(first.model_file, scheme == "cubic")
        )
        nstate = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        channels = 6 if drive is None else 9
        B = len(plans)
        per_step = FLOAT_BYTES * (m.nu + nstate + m.nsensordata) + held_bytes(channels, "held")
        building = sampling_bytes(6 * nstep + 1) + nstep * held_bytes(channels, scheme)
        per_sample = SAMPLE_OUT_BYTES + (DRIVE_SAMPLE_BYTES if drive is not None else 0)
        outputs = nsample * (per_sample if single else B * BATCH_SAMPLE_BYTES)
        return B * nstep * per_step + max(building, outputs), nstep, nsample

    def _check_memory(self, plans: Sequence[Outline], dt: float, single: bool) -> int:
        need, nstep, nsample = self.memory_bytes(plans, dt, single)
        B = len(plans)
        check_memory(
            need,
            f"MuJoCo on {B} case{'s' if B != 1 else ''} ({format_count(nstep)} steps of "
            f"{dt:.4g} s"
            f"{' each' if B != 1 else ''}, {format_count(nsample)} samples)",
        )
        return nstep

    def _run(self, plans: list[Plan], dt: float, single: bool) -> _Run:
        nstep = self._check_memory(plans, dt, single)
        stride = steps_per_sample(self.sample_period_s, dt)
        ends = np.array([p.end_time_s for p in plans])
        t_samples = sample_times(float(ends.max()), self.sample_period_s)
        nsample = t_samples.size
        # One step more than the samples need: the framepos sensor reads P before each step, so
        # the last sample's P comes from the extra step's sensor reading.
        assert nstep == (nsample - 1) * stride + 1
        B = len(plans)
        models = []
        controls: np.ndarray | None = None
        states0: np.ndarray | None = None
        scratch = None
        schemes = []
        for i, plan in enumerate(plans):
            scheme = self.control_scheme(plan)
            schemes.append(scheme)
            m = prepare_model(plan, dt, self.integrator, cubic=scheme == "cubic")
            scratch = scratch if scratch is not None else mujoco.MjData(m)
            # Controls up to the case's own last sample, then held (masked out of the maxima).
            own = min(nsample - 1, math.floor(plan.end_time_s / self.sample_period_s + 1e-9))
            own = own * stride + 1
            ctrl, history = case_controls(plan, dt, own, scheme)
            if controls is None:
                controls = np.empty((B, nstep, ctrl.shape[1]))
            controls[i, :own] = ctrl
            controls[i, own:] = ctrl[-1]
            x0 = case_state(m, plan, ctrl[0], history, scratch)
            if states0 is None:
                states0 = np.empty((B, x0.size))
            states0[i] = x0
            models.append(m)
        assert states0 is not None and controls is not None  # at least one case
        threads = 1 if single else self.threads
        datas = [mujoco.MjData(models[0]) for _ in range(threads)]
        state = np.empty((B, nstep, states0.shape[1]))
        sensordata = np.empty((B, nstep, models[0].nsensordata))
        previous = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(lambda _msg: None)  # reported below, as one line
        try:
            if single:
                run_interruptible(
                    lambda: rollout.rollout(
                        models, datas, states0, controls, state=state, sensordata=sensordata
                    )
                )
            else:
                pool = self.pool()
                run_interruptible(
                    lambda: pool.rollout(
                        models,
                        datas,
                        states0,
                        controls,
                        state=state,
                        sensordata=sensordata,
                        nstep=nstep,
                        skip_checks=True,
                    )
                )
        finally:
            mujoco.set_mju_user_warning(previous)
        _check(datas, state, dt, plans, single)
        m0 = models[0]
        if plans[0].two_inertia is None:
            link_q, link_v = np.arange(3), np.arange(3)
            motor_q = motor_v = np.zeros(0, dtype=np.int64)
        else:
            qadr, vadr = mj2.addresses(m0)
            link_q, motor_q, link_v, motor_v = qadr[:3], qadr[3:], vadr[:3], vadr[3:]
        return _Run(
            state,
            sensordata,
            t_samples,
            stride,
            nstep,
            states0,
            tuple(schemes),
            int(m0.nq),
            link_q,
            motor_q,
            link_v,
            motor_v,
            dt,
        )


def _saturated_time(run: _Run, case: int, plan: Plan) -> np.ndarray:
    """Clipped time per joint within 0 ≤ t ≤ T, counted per step from MuJoCo's motor forces."""
    drive = plan.two_inertia
    assert drive is not None
    n = min(run.nstep, math.floor(plan.duration_s / run.dt + 1e-9))
    force = np.abs(run.sensordata[case, :n, 3:6])
    return (force >= drive.tau_max * (1 - FORCE_AT_LIMIT)).sum(axis=0) * run.dt


@dataclass(frozen=True)
class _Run:
    state: np.ndarray
    sensordata: np.ndarray
    t_samples: np.ndarray
    stride: int
    nstep: int
    state0: np.ndarray
    schemes: tuple[str, ...]
    nq: int
    link_qpos: np.ndarray
    motor_qpos: np.ndarray
    link_dof: np.ndarray
    motor_dof: np.ndarray
    dt: float


def prepare_model(
    plan: Plan,
    timestep_s: float = choices.MUJOCO_TIMESTEP_S,
    integrator: Integrator = choices.DEFAULT_INTEGRATOR,
    base: mujoco.MjModel | None = None,
    cubic: bool = False,
) -> mujoco.MjModel:
    """A copy of the plan's compiled model with its drives, payload, integrator and step set.

    The file is compiled once and copied for each case (compiling costs milliseconds, copying
    microseconds), so sweeps over thousands of models stay cheap. ``base`` is another model that
    contains the arm (a scene), to edit instead (the paper's drive only). ``cubic``: the drives'
    actuators read their controls from MuJoCo's control history (module doc).
    """
    drive = plan.two_inertia
    if drive is not None:
        if base is not None:
            raise ScenarioError("a scene model shows the paper's drive; drop --drive to view it")
        m = mj2.prepare(plan.model_file, drive, timestep_s, cubic)
    else:
        source = base if base is not None else _paper_model(plan.model_file, cubic)
        m = copy.copy(source)
        m.opt.timestep = timestep_s
        configure_mujoco(
            m, plan.stiffness_nm_per_rad, plan.damping_nms_per_rad, plan.scenario.damper
        )
        if cubic:
            m.actuator_delay[:] = mj2.HISTORY_DELAY_STEPS * timestep_s
    if plan.scenario.payload_kg:
        apply_payload(m, plan.nominal, plan.scenario.payload_kg)
    m.opt.timestep = timestep_s
    m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    return m


def _paper_model(model_file: Path, cubic: bool) -> mujoco.MjModel:
    """The file's compiled model; with a control history on every drive actuator if ``cubic``."""
    if not cubic:
        return compiled(model_file)
    p = resolve(model_file)
    st = p.stat()
    return _paper_history_model(str(p.resolve()), (st.st_mtime_ns, st.st_size))


@functools.lru_cache(maxsize=8)
def _paper_history_model(path: str, stamp: tuple[int, int]) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_file(path)
    for a in spec.actuators:
        a.nsample = mj2.HISTORY_SAMPLES
        a.interp = 2  # cubic (Catmull–Rom)
    return spec.compile()


def case_controls(
    plan: Plan, timestep_s: float, nstep: int, scheme: str
) -> tuple[np.ndarray, np.ndarray | None]:
    """One case's controls (nstep, nu) for ``scheme``, and its history at t = 0 (or ``None``).

    The paper's drive: (θ_cmd, θ̇_cmd) for its six actuators; a two-inertia drive: the three
    motors' setpoints (:func:`~agrosim.engines.mujoco_two_inertia.setpoint`).

    Raises:
        ScenarioError: link-side feedback around a two-inertia drive's motor loop, which MuJoCo's
            actuators cannot realise (their force depends on their own transmission only).
    """
    drive = plan.two_inertia
    if drive is not None and plan.command.link_feedback_gain:
        raise ScenarioError(
            "MuJoCo cannot realise link-side feedback around a two-inertia drive's motor loop "
            "(an actuator's force acts along its own transmission, and this one depends on the "
            "link angle): run --compensation feedback with --engine analytic or analytic-rk4"
        )
    history = None
    if scheme == "cubic":
        values, history = plan.command.history(timestep_s, nstep, mj2.HISTORY_DELAY_STEPS)
    else:
        values = plan.command.held(timestep_s, nstep, scheme)
    if drive is None:
        return values, history
    return mj2.setpoint(drive, values), None if history is None else mj2.setpoint(drive, history)


def case_state(
    m: mujoco.MjModel,
    plan: Plan,
    ctrl0: np.ndarray,
    history: np.ndarray | None,
    d: mujoco.MjData | None = None,
) -> np.ndarray:
    """MuJoCo's full physics state of ``plan`` at rest at t = 0 (either drive)."""
    if plan.motor0 is not None:
        return mj2.initial_state(m, plan.q0, plan.motor0, ctrl0, history, d)
    x0 = initial_state(m, plan.q0, ctrl0, d, history)
    return x0


def apply_payload(m: mujoco.MjModel, arm: ArmParameters, mass_kg: float) -> None:
    """Merge a point mass at P into link 3 of ``m`` in place.

    The numbers come from :meth:`ArmParameters.with_payload`: one formula for every engine.
    """
    heavy = arm.with_payload(mass_kg)
    b = m.jnt_bodyid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "joint3")]
    m.body_mass[b] = heavy.m3
    m.body_ipos[b, 0] = heavy.r3
    m.body_inertia[b, 1] = heavy.J_Z3  # local y: the joint axis
    m.body_inertia[b, 2] = heavy.J_Y3  # local z: perpendicular, in the arm's plane
    mujoco.mj_setConst(m, mujoco.MjData(m))  # derived constants (subtree masses, ...)


def initial_state(
    m: mujoco.MjModel,
    q0: np.ndarray,
    ctrl0: np.ndarray,
    d: mujoco.MjData | None = None,
    history: np.ndarray | None = None,
) -> np.ndarray:
    """MuJoCo's full physics state at rest at t = 0 with link angles ``q0`` [rad].

    ``d`` is scratch data of a model with ``m``'s sizes, to reuse across calls; ``history``
    (4, nu) the actuators' control history at t = −4h … −h (cubic controls).
    """
    d = d if d is not None else mujoco.MjData(m)
    d.qpos[:] = q0
    d.qvel[:] = 0
    d.ctrl[:] = ctrl0
    if history is not None:
        times = m.opt.timestep * np.arange(-mj2.HISTORY_SAMPLES, 0, dtype=float)
        for a in range(m.nu):
            mujoco.mj_initCtrlHistory(m, d, a, times, np.ascontiguousarray(history[:, a]))
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state0, spec)
    return state0


def step_controls(
    plan: Plan, timestep_s: float, nstep: int, control_timing: ControlTiming = "midpoint"
) -> np.ndarray:
    """Held controls (nstep, 6) of the paper's six drive actuators: θ_cmd and θ̇_cmd."""
    return plan.command.held(timestep_s, nstep, control_timing)


def static_equilibrium_mujoco(
    m: mujoco.MjModel, q_cmd: np.ndarray, d: mujoco.MjData | None = None
) -> np.ndarray:
    """Link angles at rest with the springs commanded to ``q_cmd`` [rad], from MuJoCo's gravity.

    Fixed-point iteration θ ← θ_cmd − G(θ)/k with G from MuJoCo's recursive Newton–Euler at zero
    velocity and acceleration; it contracts by |∂G/∂θ|/k ≈ 4e-3 per iteration for this arm. An
    independent check of the plan's equilibrium (tests/test_engines.py).
    """
    d = d if d is not None else mujoco.MjData(m)
    kp = m.actuator_gainprm[:3, 0].copy()
    q = np.array(q_cmd, dtype=float)
    g = np.empty(m.nv)
    for _ in range(100):
        d.qpos[:] = q
        d.qvel[:] = 0
        mujoco.mj_kinematics(m, d)  # frames
        mujoco.mj_comPos(m, d)  # centres of mass and motion axes, which mj_rne needs
        mujoco.mj_rne(m, d, 0, g)  # flg_acc = 0 and q̇ = 0: the gravity torque alone
        q_new = q_cmd - g / kp
        if np.max(np.abs(q_new - q)) < 1e-15:
            return q_new
        q = q_new
    return q


def _check(
    datas: list[mujoco.MjData],
    state: np.ndarray,
    timestep_s: float,
    plans: Sequence[Plan],
    single: bool,
) -> None:
    """Raise on a MuJoCo warning or a non-finite state, naming when (and which case) it happened.

    On an unstable step MuJoCo resets the data, so its clock jumps back: the first such step.
    """
    expected = timestep_s * np.arange(1, state.shape[1] + 1)
    bad = (np.abs(state[:, :, 0] - expected) > 0.5 * timestep_s) | ~np.isfinite(state).all(-1)
    warnings = {
        mujoco.mjtWarning(i).name
        for d in datas
        for i in range(mujoco.mjtWarning.mjNWARNING)
        if d.warning[i].number > 0
    }
    if not warnings and not bad.any():
        return
    where: dict[str, Any] = {}
    if bad.any():
        case, step = (int(x) for x in np.argwhere(bad)[0])
        where = {"case": case, "t": expected[step] - timestep_s}
    if single:
        when = f" at t = {where['t']:.6g} s" if where else ""
        name = sorted(warnings)[0] if warnings else "a non-finite state"
        cause = (
            f"the simulation went unstable with a step of {timestep_s:.4g} s"
            if name in ("mjWARN_BADQACC", "a non-finite state")
            else "the simulation is not trustworthy"
        )
        raise SimulationError(f"MuJoCo warned {name}{when}: {cause}")
    if not where:
        raise SimulationError("MuJoCo warned during the batch; the results are not trustworthy")
    s = plans[where["case"]].scenario
    raise SimulationError(
        f"{s.name} went unstable in MuJoCo at t = {where['t']:.6g} s with a step of "
        f"{timestep_s:.4g} s"
    )

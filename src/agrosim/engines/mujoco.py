"""MuJoCo engine: the arm's MJCF model stepped with its actuators fed the planned command.

The drive actuators receive θ_cmd (position actuators) and θ̇_cmd (velocity actuators, for the
``relative`` damper reading). MuJoCo holds a control constant over a step, so each step's control
is the command at the middle of the step: this makes the step's impulse second-order accurate in
the step (a command taken at the start of the step lags by half a step, which costs ~1 mm of
error at variant III's speeds).

One case or many, every step runs in one multithreaded ``mujoco.rollout`` call with
precomputed controls (cases that differ in drives or payload are separate ``MjModel`` copies
edited in place, same size signature); P is read from the ``framepos`` sensor of site ``P``.

The step is checked against the fastest mode of each plan (:mod:`agrosim.engines.stepping`):
the default 0.25 ms is refined where the arm needs it, a step the user gave is refused if it is
too large. Before anything is allocated the run's memory is estimated and checked
(:mod:`agrosim.scenario.budget`).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import mujoco
import numpy as np
from mujoco import rollout

from agrosim import choices
from agrosim.choices import ControlTiming, Integrator
from agrosim.control.command import KEPT_BYTES, sampling_bytes
from agrosim.engines.base import (
    BatchResult,
    Case,
    EngineBase,
    SimulationResult,
    run_interruptible,
    worker_running,
)
from agrosim.engines.sampling import sample_times, steps_per_sample
from agrosim.engines.stepping import Step, choose_step
from agrosim.errors import SimulationError
from agrosim.model import ArmParameters, compiled
from agrosim.physics.drives import configure_mujoco
from agrosim.plan import Outline, Plan, as_outline, as_plan
from agrosim.scenario.budget import (
    FLOAT_BYTES,
    available_cores,
    check_memory,
    check_threads,
    format_count,
)

SAMPLE_OUT_BYTES = 800
"""Memory per output sample of one case's time series [bytes]: the result's 13 float64, the
commanded P and angles sampled there (:data:`~agrosim.control.command.SAMPLE_BYTES`) and the
summary's temporaries."""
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
    """``midpoint`` (default) or ``start`` of each step for the held command."""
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

    def simulate(self, case: Case) -> SimulationResult:
        """Simulate one case; returns its time series."""
        plan = as_plan(case)
        step = self.step_for(plan)
        run = self._run([plan], step.timestep_s, single=True)
        stride = run.stride
        q = np.vstack([plan.q0, run.state[0, stride - 1 : run.nstep - 1 : stride, 1:4]])
        p = run.sensordata[0, ::stride, :3].copy()  # not a view: the step buffers can go
        t_out = run.t_samples
        q_cmd, _ = plan.command.sample(t_out)
        settings = {
            "integrator": self.integrator,
            "timestep_s": step.timestep_s,
            "timestep_refined": step.refined,
            "sample_period_s": self.sample_period_s,
            "control_timing": self.control_timing,
            **plan.drive_settings(),
            "mujoco_version": mujoco.__version__,
        }
        return SimulationResult(
            self.name,
            plan.scenario,
            plan.duration_s,
            t_out,
            plan.p_cmd(t_out),
            p,
            q_cmd,
            q,
            settings,
        )

    def simulate_batch(self, cases: Sequence[Case]) -> BatchResult:
        """Simulate every case, one ``rollout`` call per step size; returns the error maxima.

        Cases whose fastest mode needs a finer step than the default run in a call of their
        own, so every case's numbers are those of its own single run.
        """
        plans = [as_plan(c) for c in cases]
        steps = [self.step_for(p).timestep_s for p in plans]
        groups: dict[float, list[int]] = {}
        for i, dt in enumerate(steps):
            groups.setdefault(dt, []).append(i)
        parts = [(idx, self._maxima([plans[i] for i in idx], dt)) for dt, idx in groups.items()]
        return BatchResult.merge(parts, len(plans))

    def _maxima(self, plans: list[Plan], dt: float) -> BatchResult:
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
        return BatchResult(T, motion, total, final, norm)

    def memory_bytes(
        self, plans: Sequence[Outline], timestep_s: float, single: bool
    ) -> tuple[float, int, int]:
        """(estimated peak memory [bytes], steps, samples) of one rollout call over ``plans``.

        Per case and step: the controls (6 float64), MuJoCo's full physics state and the sensor
        readings, and the command's half-step grid each case keeps; the block being sampled and
        a case's controls while they are built; then the outputs per sample
        (tests/test_budget.py checks the estimate against ``tracemalloc``).
        """
        stride = steps_per_sample(self.sample_period_s, timestep_s)
        end = max(p.end_time_s for p in plans)
        nsample = math.floor(end / self.sample_period_s + 1e-9) + 1
        nstep = (nsample - 1) * stride + 1
        m = compiled(plans[0].model_file)
        nstate = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        B = len(plans)
        per_step = FLOAT_BYTES * (6 + nstate + m.nsensordata) + 2 * KEPT_BYTES
        building = sampling_bytes(2 * nstep + 1) + nstep * 6 * FLOAT_BYTES
        outputs = nsample * (SAMPLE_OUT_BYTES if single else B * BATCH_SAMPLE_BYTES)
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
        B = len(plans)
        stride = steps_per_sample(self.sample_period_s, dt)
        ends = np.array([p.end_time_s for p in plans])
        t_samples = sample_times(float(ends.max()), self.sample_period_s)
        # One step more than the samples need: the framepos sensor reads P before each step, so
        # the last sample's P comes from the extra step's sensor reading.
        assert nstep == (t_samples.size - 1) * stride + 1
        models = []
        controls = np.empty((B, nstep, 6))
        states0: np.ndarray | None = None
        scratch = None
        for i, plan in enumerate(plans):
            m = prepare_model(plan, dt, self.integrator)
            scratch = scratch if scratch is not None else mujoco.MjData(m)
            # Controls up to the case's own last sample, then held (masked out of the maxima).
            own = min(t_samples.size - 1, math.floor(plan.end_time_s / self.sample_period_s + 1e-9))
            own = own * stride + 1
            controls[i, :own] = step_controls(plan, dt, own, self.control_timing)
            controls[i, own:] = controls[i, own - 1]
            x0 = initial_state(m, plan.q0, controls[i, 0], scratch)
            if states0 is None:
                states0 = np.empty((B, x0.size))
            states0[i] = x0
            models.append(m)
        assert states0 is not None  # at least one case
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
        return _Run(state, sensordata, t_samples, stride, nstep)


@dataclass(frozen=True)
class _Run:
    state: np.ndarray
    sensordata: np.ndarray
    t_samples: np.ndarray
    stride: int
    nstep: int


def prepare_model(
    plan: Plan,
    timestep_s: float = choices.MUJOCO_TIMESTEP_S,
    integrator: Integrator = choices.DEFAULT_INTEGRATOR,
    base: mujoco.MjModel | None = None,
) -> mujoco.MjModel:
    """A copy of the plan's compiled model with its drives, payload, integrator and step set.

    The file is compiled once and copied for each case (compiling costs milliseconds, copying
    microseconds), so sweeps over thousands of models stay cheap. ``base`` is another model that
    contains the arm (a scene), to edit instead.
    """
    m = copy.copy(base if base is not None else compiled(plan.model_file))
    if plan.scenario.payload_kg:
        apply_payload(m, plan.nominal, plan.scenario.payload_kg)
    configure_mujoco(m, plan.stiffness_nm_per_rad, plan.damping_nms_per_rad, plan.scenario.damper)
    m.opt.timestep = timestep_s
    m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    return m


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
    m: mujoco.MjModel, q0: np.ndarray, ctrl0: np.ndarray, d: mujoco.MjData | None = None
) -> np.ndarray:
    """MuJoCo's full physics state at rest at t = 0 with link angles ``q0`` [rad].

    ``d`` is scratch data of a model with ``m``'s sizes, to reuse across calls.
    """
    d = d if d is not None else mujoco.MjData(m)
    d.qpos[:] = q0
    d.qvel[:] = 0
    d.ctrl[:] = ctrl0
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state0, spec)
    return state0


def step_controls(
    plan: Plan, timestep_s: float, nstep: int, control_timing: ControlTiming = "midpoint"
) -> np.ndarray:
    """Controls (nstep, 6) for the six drive actuators: θ_cmd and θ̇_cmd held over each step."""
    if control_timing == "midpoint":
        q, qd = plan.command.half_steps(timestep_s, nstep)
        return np.concatenate([q[1::2], qd[1::2]], axis=-1)
    q, qd = plan.command.sample(timestep_s * np.arange(nstep))
    return np.concatenate([q, qd], axis=-1)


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

"""Every choice agrosim offers, its allowed values and its default, and every named number.

This module is the one place where a choice is defined. The scenario's fields, the command
line's ``choices=`` and defaults, the reproduction study's factorial, the sweep's defaults and
the report's wording are all derived from it; a test checks that nothing else spells them out.
It imports nothing but the standard library, so the command line can use it before any heavy
import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

from agrosim.errors import ScenarioError


@dataclass(frozen=True)
class Choice:
    """A named choice: its allowed values, its default, and one line saying what it means."""

    name: str
    """The scenario field (and command-line flag without ``--``)."""
    values: tuple[str, ...]
    """The allowed values, in the order they are listed."""
    default: str
    """The value used when none is given."""
    help: str
    """What the choice means, in a few words (command-line help and reports)."""

    def __post_init__(self) -> None:
        if self.default not in self.values:
            raise ValueError(f"{self.name}: default {self.default!r} not in {self.values}")

    def check(self, value: object) -> None:
        """Raise :class:`~agrosim.errors.ScenarioError` (one line) unless ``value`` is allowed."""
        if value not in self.values:
            raise ScenarioError(
                f"{self.name} = {value!r} is unknown; use one of {', '.join(self.values)}"
            )


DamperReading = Literal["absolute", "relative"]
"""``absolute``: τ = k(θ_cmd − θ) − c θ̇ (link against ground); ``relative``:
τ = k(θ_cmd − θ) + c(θ̇_cmd − θ̇) (the textbook Kelvin–Voigt element between drive and link)."""
Branch = Literal["up", "down"]
"""IK branch: ``up`` takes the printed ``+`` in eq. (8) (elbow above the shoulder–P line, θ3 ≤ 0);
``down`` takes ``−`` (elbow below, θ3 ≥ 0)."""
InitialState = Literal["equilibrium", "undeflected"]
"""At rest in static equilibrium under gravity, or undeflected (θ = θ_cmd)."""
ProfileName = Literal["trapezoid", "sine", "scurve", "smooth-jerk"]
"""Speed profile along the path: constant-acceleration ramps (the paper's reading), sin²
acceleration ramps, the time-optimal jerk-limited S-curve (``ruckig``), or an S-curve whose jerk
pulses are sin² shaped (continuous jerk and snap)."""
Equations = Literal["derived", "printed"]
"""Equations of motion: this project's verified derivation, or eqs (1)–(3) as printed."""
CompensationName = Literal["none", "static", "feedforward", "feedback"]
"""Drive command shaping: none (the paper's setup), static-deflection pre-compensation,
model-inversion feedforward, feedforward plus link-side feedback."""
Integrator = Literal["RK4", "implicitfast", "Euler", "implicit"]
"""MuJoCo integrator."""
EngineName = Literal["mujoco", "analytic", "analytic-rk4"]
AdaptiveSolver = Literal["compiled", "scipy"]
"""``mujoco``: MuJoCo stepping the MJCF model; ``analytic``: the analytic model with an
adaptive-step solver; ``analytic-rk4``: the analytic model, fixed-step RK4, compiled, batched."""
AdaptiveMethod = Literal["DOP853", "LSODA", "Radau", "BDF"]
"""``scipy.integrate.solve_ivp`` method of the adaptive engine's two-inertia runs (DOP853, or an
implicit one for very stiff motor loops)."""
ControlTiming = Literal["auto", "midpoint", "start", "mean", "cubic"]
"""How MuJoCo's controls follow the command between steps: held at the step's ``midpoint`` or
``start``, held at the command's exact ``mean`` over the step, or ``cubic``: read at every RK4
stage from MuJoCo's control history (Catmull–Rom cubic through the step nodes). ``auto``: the
drive's own choice (:mod:`agrosim.engines.mujoco`)."""
DriveModel = Literal["paper", "two-inertia"]
"""``paper``: the paper's Kelvin–Voigt drive, an ideal motor putting the commanded angle at the
spring's end; ``two-inertia``: the elastic joint with rotor inertia, a motor-side position loop
and a torque limit (:mod:`agrosim.physics.two_inertia`)."""
ShaperName = Literal["none", "zv", "zvd", "ei", "zv2", "zvd2"]
"""Input shaper of the path's time law (:mod:`agrosim.control.shaping`): none; zero vibration
(ZV), zero vibration and derivative (ZVD) or extra-insensitive (EI) on the arm's lowest mode;
``zv2``, ``zvd2``: ZV or ZVD on each of the two lowest modes, convolved."""
ShaperPose = Literal["end", "mid-braking", "start"]
"""The pose whose linearised modes a shaper is designed for: the segment's end pose (where the
arm rings after braking), the middle of braking, or the start pose."""

DEFAULT_DAMPER: DamperReading = "absolute"
DEFAULT_BRANCH: Branch = "up"
DEFAULT_INITIAL: InitialState = "equilibrium"
DEFAULT_PROFILE: ProfileName = "trapezoid"
DEFAULT_EQUATIONS: Equations = "derived"
DEFAULT_COMPENSATION: CompensationName = "none"
DEFAULT_INTEGRATOR: Integrator = "RK4"
DEFAULT_ENGINE: EngineName = "mujoco"
DEFAULT_ADAPTIVE_SOLVER: AdaptiveSolver = "compiled"
DEFAULT_CONTROL_TIMING: ControlTiming = "auto"
DEFAULT_DRIVE: DriveModel = "paper"
DEFAULT_SHAPER: ShaperName = "none"
DEFAULT_SHAPER_POSE: ShaperPose = "end"
DEFAULT_SHAPED_KIND: ShaperName = "zvd"
"""The shaper that ``--compensation shaped`` (no kind given) means."""

DAMPER = Choice(
    "damper",
    get_args(DamperReading),
    DEFAULT_DAMPER,
    "damper reading: absolute −c θ̇ (link against ground) or relative c(θ̇_cmd − θ̇)",
)
BRANCH = Choice(
    "branch", get_args(Branch), DEFAULT_BRANCH, "IK branch of eq. (8): printed + (up) or −"
)
INITIAL = Choice(
    "initial",
    get_args(InitialState),
    DEFAULT_INITIAL,
    "initial state: at rest in static equilibrium, or undeflected",
)
PROFILE = Choice(
    "profile",
    get_args(ProfileName),
    DEFAULT_PROFILE,
    "speed profile: constant-acceleration ramps, sin² ramps, jerk-limited S-curve (ruckig), "
    "or S-curve with sin² jerk pulses",
)
PAPER_PROFILE = Choice(
    "profile",
    PROFILE.values[:2],
    DEFAULT_PROFILE,
    "the paper's readings of its speed profile: constant-acceleration or sin² ramps",
)
"""The profiles the paper's Table 1 can mean (the smooth S-curves are this project's)."""
EQUATIONS = Choice(
    "equations",
    get_args(Equations),
    DEFAULT_EQUATIONS,
    "equations of motion: the verified derivation or eqs (1)-(3) as printed",
)
COMPENSATION = Choice(
    "compensation",
    get_args(CompensationName),
    DEFAULT_COMPENSATION,
    "drive command shaping (none is the paper's setup)",
)
INTEGRATOR = Choice("integrator", get_args(Integrator), DEFAULT_INTEGRATOR, "MuJoCo integrator")
ADAPTIVE_METHOD = Choice(
    "method",
    get_args(AdaptiveMethod),
    "DOP853",
    "solve_ivp method of the adaptive engine (two-inertia drives)",
)
ENGINE = Choice("engine", get_args(EngineName), DEFAULT_ENGINE, "simulation engine")
ADAPTIVE_SOLVER = Choice(
    "solver",
    get_args(AdaptiveSolver),
    DEFAULT_ADAPTIVE_SOLVER,
    "DOP853 of the adaptive analytic engine: compiled with numba, or scipy's (its cross-check)",
)
CONTROL_TIMING = Choice(
    "control_timing",
    get_args(ControlTiming),
    DEFAULT_CONTROL_TIMING,
    "how MuJoCo's controls follow the command within a step",
)
DRIVE = Choice(
    "drive",
    get_args(DriveModel),
    DEFAULT_DRIVE,
    "drive model: the paper's ideal drive, or a two-inertia drive from a file (--drive FILE.toml)",
)

GlBackend = Literal["egl", "osmesa", "glfw"]
"""MuJoCo's offscreen OpenGL backend (``MUJOCO_GL``) for renders: EGL and OSMesa work without a
display (EGL through Mesa without a GPU); GLFW needs one."""
DEFAULT_GL_BACKENDS: tuple[GlBackend, ...] = ("egl", "osmesa")
"""Backends tried in order when ``MUJOCO_GL`` is not set (the ones that need no display)."""
SCENARIO_UPPER_LIMITS = {
    "vmax_mps": 1e3,
    "amax_mps2": 1e6,
    "jmax_mps3": 1e9,
    "stiffness_nm_per_rad": 1e12,
    "damping_nms_per_rad": 1e9,
    "payload_kg": 1e3,
    "controller_mass_scale": 1e3,
    "controller_stiffness_scale": 1e3,
    "feedback_gain": 1e6,
}
"""Largest value a scenario takes per field (units as the field's): beyond, this 2 m arm's
numbers overflow or its matrices lose every digit (a 1e50 kg payload makes M singular to double
precision, c = 1e20 N·m·s/rad the mode problem's M negligible, v_max = 1e308 m/s a motion of
1e-308 s), so a run could only crash or print noise. Far above anything a picker arm does:
2π rad/s at the wrist is about 12 m/s."""
SCENARIO_LOWER_LIMITS = {"controller_mass_scale": 1e-3, "controller_stiffness_scale": 1e-3}
"""Smallest value of the controller's model-error ratios (it cannot know a drive 1000× softer)."""
MUJOCO_GL_VALUES = ("egl", "osmesa", "glfw", "glx", "enable", "enabled", "on", "true", "1")
MUJOCO_GL_OFF = ("disable", "disabled", "off", "false", "0")
"""The values of ``MUJOCO_GL`` MuJoCo's Python bindings accept on Linux (they refuse any other
when imported, ``mujoco/rendering/classic/gl_context.py``), and those that turn rendering off."""
GL_BACKEND = Choice(
    "MUJOCO_GL",
    get_args(GlBackend),
    DEFAULT_GL_BACKENDS[0],
    "MuJoCo's OpenGL backend for renders",
)
SchedulerScheme = Literal["tcp", "tls", "ws", "wss", "ucx"]
"""Address schemes of a Dask scheduler another process can reach (Dask's own, less ``inproc``)."""
SCHEDULER_SCHEME = Choice(
    "scheduler scheme",
    get_args(SchedulerScheme),
    "tcp",
    "address scheme of the Dask scheduler (an address without one is tcp)",
)
SHAPER = Choice(
    "shaper",
    get_args(ShaperName),
    DEFAULT_SHAPER,
    "input shaper of the path's time law, designed on the arm's lowest mode(s)",
)
SHAPER_POSE = Choice(
    "shaper_pose",
    get_args(ShaperPose),
    DEFAULT_SHAPER_POSE,
    "pose whose linearised modes the shaper is designed for",
)

MODELLING_CHOICES: tuple[Choice, ...] = (DAMPER, PAPER_PROFILE, BRANCH, INITIAL, EQUATIONS)
"""The choices the paper leaves open, crossed in the reproduction study's factorial."""
SCENARIO_CHOICES: tuple[Choice, ...] = (
    DAMPER,
    PROFILE,
    BRANCH,
    INITIAL,
    COMPENSATION,
    SHAPER,
    SHAPER_POSE,
)
"""The choices that are fields of a scenario (``equations`` belongs to the analytic engines)."""

SHAPED = "shaped"
"""The command line's shorthand for input shaping: ``--compensation shaped[:KIND]`` means
``--compensation none --shaper KIND``; ``COMPENSATION+shaped[:KIND]`` shapes on top of another
compensation (e.g. ``feedforward+shaped:zvd``)."""


def split_compensation(value: str) -> tuple[str, str | None]:
    """A compensation value, or its shorthand, as (compensation, shaper or ``None``).

    ``shaped`` → (``none``, :data:`DEFAULT_SHAPED_KIND`); ``shaped:KIND`` → (``none``, KIND);
    ``COMP+shaped[:KIND]`` → (COMP, KIND); any other value → (value, ``None``): it names no
    shaper. Both parts are checked against :data:`COMPENSATION` and :data:`SHAPER`.

    Raises:
        ScenarioError: an unknown compensation or shaper kind (one line, naming the allowed ones).
    """
    if not isinstance(value, str):
        raise ScenarioError(f"compensation = {value!r} must be a string")
    base, plus, shaped = value.partition("+")
    if not plus and base.split(":")[0] == SHAPED:
        base, shaped = COMPENSATION.default, value
    if not shaped:
        if base not in COMPENSATION.values:
            raise ScenarioError(
                f"compensation = {value!r} is unknown; use one of {', '.join(compensation_specs())}"
            )
        return base, None
    head, colon, kind = shaped.partition(":")
    kinds = shaper_kinds()
    if (
        head != SHAPED
        or base not in COMPENSATION.values
        or (kind and kind not in kinds)
        or (colon and not kind)
    ):
        raise ScenarioError(
            f"compensation = {value!r} is unknown; use one of {', '.join(compensation_specs())}"
        )
    return base, kind or DEFAULT_SHAPED_KIND


def shaper_kinds() -> tuple[str, ...]:
    """The shapers proper: every value of :data:`SHAPER` but its default (no shaping)."""
    return tuple(v for v in SHAPER.values if v != SHAPER.default)


def compensation_specs() -> tuple[str, ...]:
    """Every value ``--compensation`` accepts, shorthand for shaping included (for messages)."""
    kinds = "|".join(shaper_kinds())
    return (*COMPENSATION.values, f"{SHAPED}[:{kinds}]", f"COMPENSATION+{SHAPED}[:KIND]")


def compensation_label(compensation: str, shaper: str) -> str:
    """The one-word name of a compensation and a shaper: ``feedforward+shaped:zvd`` and the like.

    The inverse of :func:`split_compensation` (``shaped:KIND`` when there is only a shaper).
    """
    if shaper == SHAPER.default:
        return compensation
    shaped = f"{SHAPED}:{shaper}"
    return shaped if compensation == COMPENSATION.default else f"{compensation}+{shaped}"


# --- Run settings --------------------------------------------------------------------------------

TAIL_S = 0.5
"""Settling time simulated after the motion ends [s]."""
SAMPLE_PERIOD_S = 1e-3
"""Spacing of every engine's output samples [s]."""
MUJOCO_TIMESTEP_S = 2.5e-4
"""MuJoCo's step [s]: with RK4 the error agrees with the analytic engine to < 0.1 µm."""
RK4_TIMESTEP_S = 5e-4
"""Step of the batched fixed-step RK4 engine [s]."""
ANALYTIC_RTOL = 1e-10
"""Relative tolerance of the adaptive analytic engine."""
ANALYTIC_ATOL = 1e-12
"""Absolute tolerance of the adaptive analytic engine [rad], [rad/s]."""
FEEDBACK_GAIN = 4.0
"""γ of the ``feedback`` compensation: the link-angle error is fed back at γ times the drive."""
AMAX_PER_VMAX_PER_S = 5.0
"""a_max / v_max of all three Table 1 variants [1/s] (1.855/0.371 = 9.276/1.855 = 5.0)."""
JOINT_SPEED_LIMIT_RAD_S = 2 * math.pi
"""The paper's range of relative joint speeds, 0 … 2π rad/s."""

# --- What a step may be: the engines' step criteria (validation/step_accuracy.py) ---------------

PATH_MODE_SAMPLES = 17
"""Poses along the commanded line at which the arm is linearised (both ends included)."""
RK4_MAX_STEP_RATE = 0.25
"""Largest h·|λ| the batched RK4 engine accepts, |λ| the fastest linearised eigenvalue along
the path. RK4 is stable up to h·|λ| = 2√2 on the imaginary axis (2.79 on the negative real one);
for accuracy its phase error per period of the fastest mode, 2π (h|λ|)⁴/120, must be small:
at 0.25 the pointwise gap to a step 8× smaller was ≤ 4.0e-4 of max |Δp| for k from 1e6 to 1e10
N·m/rad and c from 0 to 2e4 N·m·s/rad, and for two-inertia drives whose motor loops are the
fastest modes (at 0.5: 5.3e-3; ``python validation/step_accuracy.py``)."""
MUJOCO_RK4_MAX_STEP_RATE = 0.2
"""Largest h·|λ| for MuJoCo's RK4: its control is held over each step, which makes it
second-order in h·|λ|; at 0.2 the gap was ≤ 5.4e-4 of max |Δp| over the same cases (at 0.25 up
to 1.6e-3)."""
MUJOCO_FIRST_ORDER_MAX_STEP_RATE = 1.0
"""Largest h·|λ| for MuJoCo's first-order integrators (Euler, implicit, implicitfast): half the
stability limit h·ω = 2 of semi-implicit Euler on an undamped spring. Their error is O(h)
whatever the mode (the README's engine-agreement table), so only stability is checked."""
ADAPTIVE_RADIANS_PER_STEP = 1.1
"""How far, in radians of the fastest mode, DOP853 at the default tolerances advances per step at
most: measured 0.34 (k = 2.5e4 N·m/rad) to 1.08 (k = 1e9) on variant III, so a run of length T
needs at least |λ| T / 1.1 steps (the prediction the adaptive engine is refused on)."""
DEFLECTION_WARNING_FRACTION = 0.05
"""Static deflection of P, as a fraction of the reach l2 + l3, above which a run is warned
about: the paper's drives sag 0.2 % of the reach; at 5 % a drive is wound by ~3°."""

# --- What a run may use: limits checked before anything is allocated -----------------------------

MAX_MEMORY_BYTES = 2 * 1024**3
"""Default memory budget of one run [bytes]: every command estimates what it will allocate
(samples, steps, buffers, frames) and refuses, before allocating, a run above it."""
MAX_MEMORY_ENV = "AGROSIM_MAX_MEMORY"
"""Environment variable that overrides :data:`MAX_MEMORY_BYTES` (``--max-memory`` overrides it)."""
MAX_ADAPTIVE_STEPS = 100_000
"""Most steps the adaptive analytic engine may be predicted to need for one case (with a
Python right-hand side, about a millisecond each)."""
MAX_ADAPTIVE_STEPS_ENV = "AGROSIM_MAX_STEPS"
"""Environment variable that overrides :data:`MAX_ADAPTIVE_STEPS` (``--max-steps`` overrides
it)."""

# --- The paper's data and published results, and the reproduction study -------------------------

TABLE1_START_M = (0.5, 0.5, 0.0)
"""Start of P in every variant of Table 1 [m]."""
TABLE1_END_M = (-0.3, 1.25, 1.0)
"""End of P in every variant of Table 1 [m] (the table prints V_x without its sign)."""
TABLE1_VARIANTS: dict[str, tuple[float, float]] = {
    "I": (0.371, 1.855),
    "II": (1.855, 9.276),
    "III": (3.710, 18.551),
}
"""Table 1: variant -> (V_max [m/s], a_P [m/s²])."""

PAPER_MAX_DZ_M = {"I": 5.836e-3, "II": 0.023, "III": 0.045}
"""The paper's max Δp_z per Table 1 variant [m] (section "Wnioski")."""
REPRODUCTION_TOLERANCE = 0.05
"""Relative difference under which a published maximum counts as reproduced."""
REPRODUCTION_PROCESSES = 2
"""Processes ``agrosim reproduce`` runs in: its input-shaping and real-drive parts beside the rest
(:mod:`agrosim.studies.beside`) when two cores are there; 1 runs everything in one."""
TOLERANCES_M = (1e-3, 2e-3, 5e-3)
"""Gripper tolerances of the speed–accuracy frontier [m]."""
FRONTIER_SEARCH_VMAX_MPS = (0.05, 12.0)
"""Range of the frontier's search over v_max [m/s]."""
REAL_FRONTIER_SEARCH_VMAX_MPS = (0.2, 12.0)
"""Range of the real drive's frontier search [m/s]. Its runs last L/v, so the slowest speed sets
the search's cost; below 0.2 m/s only the uncompensated drive's static sag matters."""
REAL_FRONTIER_GRID = 13
"""Points of the real drive's coarse frontier grid (then 7 bisections: the paper drive's
resolution, 0.4 % in v_max)."""
FRONTIER_MODEL_ERROR = "stiffness −10 %"
"""The controller-model error of the second frontier (the worst one for the feedforward)."""
JOINT_SPEED_THRESHOLD_TOL_MPS = 1e-3
"""Width of the bracket to which the v_max where a joint first exceeds
:data:`JOINT_SPEED_LIMIT_RAD_S` (a_max = :data:`AMAX_PER_VMAX_PER_S` · v_max) is bisected [m/s]."""
MOTION_MAXIMA_TAIL_S = 0.01
"""Tail of runs whose only results are maxima over the motion 0 ≤ t ≤ T [s] (the factorial, the
fit, its valley): the batched engine stops each case at T + tail, and its maxima over t ≤ T do
not depend on the tail."""
FIT_MISFIT_LEVELS = (0.01, 0.05)
"""Misfit levels (largest |relative difference| from the three published maxima) at which the
fit's valley reports the ranges of k and c/k."""
FIT_VALLEY_STIFFNESS_SPAN = (0.72, 1.6)
"""The valley's grid of k spans these multiples of the fitted k (log-spaced)."""
FIT_VALLEY_LAG_SPAN = (0.9, 1.1)
"""The valley's grid of c/k spans these multiples of the fitted c/k (evenly spaced)."""
FIT_VALLEY_GRID = (7, 5)
"""Points of the valley's simulated grid, k × c/k; between them each variant's maximum is
interpolated by a bicubic spline (checked against direct runs in every reproduction)."""
FIT_VALLEY_FINE = 401
"""Points per axis of the fine grid the interpolated misfit is evaluated on."""
ENGINE_AGREEMENT_M = 2e-6
"""Largest pointwise gap of Δp(t) allowed between MuJoCo (RK4, its default step) and the analytic
engine over the Table 1 variants and both damper readings [m] (asserted by the tests)."""

# --- Modes and input shaping ---------------------------------------------------------------------

EI_VTOL = 0.05
"""V_tol of the extra-insensitive shaper, and the residual vibration under which a shaper's
frequency error counts as tolerated (its insensitivity band) [1]."""
SHAPING_ERRORS = tuple(round(0.1 * i, 1) for i in range(-3, 4))
"""The controller's frequency errors δ of the robustness study's runs, −30 … +30 % [1] (the
theory curves beside them are drawn on a fine grid)."""
SHAPING_COMBINATION_ERROR = -0.10
"""The controller's drive-stiffness error of the combination study (feedforward with and without
shaping): k_controller = (1 − 0.10) k [1]."""
RING_MATCH_TOLERANCE = 0.01
"""Largest relative gap between the fitted ring's frequency and a linearised mode's for the
ring to count as the arm's natural oscillation [1]."""
SETTLE_BAND_M = 1e-4
"""Distance from its rest offset within which the ringing arm counts as settled [m]."""
RING_MODES = 3
"""Damped sinusoids fitted to the ring after braking: the arm's three modes (the in-plane
shoulder mode, the joint-1 swing and the elbow mode)."""
MODES_ALONG_SAMPLES = 11
"""Poses along a path at which ``agrosim modes --path`` linearises the arm."""
MODES_ALONG_MAX_SAMPLES = 10_000
"""Most poses ``agrosim modes --path --samples`` takes: a few seconds of eigenvalue problems
and a few MB of ``modes.json`` (what a path's modes can need; more only fills memory)."""
MODAL_MAP_STEP_M = 0.05
"""Grid spacing of the workspace map of the lowest natural frequency [m]."""

# --- Pick cycles ---------------------------------------------------------------------------------

CYCLE_PHASES = ("move", "dwell", "return")
"""The ``phase`` column of a cycle's ``timeseries.csv``: moving towards a fruit (the approach line
included), dwelling at it (waiting until settled included), returning to the home point."""
PLANNERS = ("agrosim", "baseline")
"""The two cycle planners: agrosim's compliance-aware one, and the compliance-unaware baseline
(time-optimal jerk-limited motion, then waiting until the arm settles)."""
CYCLE_LIMITS_VARIANT = "III"
"""The Table 1 variant whose largest joint acceleration and jerk are a task's default limits."""
CYCLE_LIMITS_PROFILE: ProfileName = "sine"
"""The profile that variant is read with for those defaults: the sin² ramps, whose jerk is
finite (the trapezoid's acceleration jumps, so its jerk is unbounded)."""
CYCLE_LIMITS_SAMPLES = 4001
"""Samples per smooth piece of that path at which its joint acceleration and jerk are taken."""
RUCKIG_LIMIT_RANGE = (1e-2, 1e6)
"""Joint limits (speed, acceleration, jerk; rad and s) within which Ruckig times this arm's
moves: far outside, its solver's floating-point steps fail or a move outlasts its duration
limit, and the error says so with this range."""
CYCLE_JERK_STEP_S = 1e-6
"""Step of the central difference of θ̈ that gives that path's joint jerk [s]."""
CYCLE_TAIL_S = 0.01
"""Time simulated after a cycle ends at rest at home [s]."""
SETTLE_HORIZON_S = 2.0
"""Longest wait for the arm to settle within tolerance that the planners simulate [s]."""
CYCLE_ENGINE_AGREEMENT = 0.05
"""Largest relative gap between MuJoCo's and the analytic engine's error maxima of a window
(dwell, approach line) for the two to agree [1] (below :data:`ENGINE_AGREEMENT_M` the gap is
compared with that instead: the engines' stated pointwise agreement)."""
CYCLE_PRINT_FLOOR_M = 1e-9
"""Errors below this are printed by ``agrosim cycle`` as ``<0.001`` µm [m]: under a nanometre
they are the integrators' own rounding (the compiled and scipy DOP853 differ by 1e-10 m), and
their digits change with the order of floating-point sums (``cycle.json`` keeps every digit)."""
CANOPY_SEED = 17
"""Seed of the canopy-like fruit positions of the pick-cycle benchmark."""
CANOPY_FRUITS = 50
"""Fruits in the benchmark's canopy."""
CANOPY_CLUSTERS = 12
"""Clusters (fruiting branches) the benchmark's fruits hang in."""
CANOPY_WALL_M = ((-0.6, 0.6), (1.05, 1.35), (0.7, 1.6))
"""The fruiting wall the clusters' centres are drawn in, uniformly: x, y, z ranges [m] — a
trellised row about 1.2 m in front of the arm's base, 0.7 to 1.6 m high."""
CANOPY_SPREAD_M = (0.06, 0.03, 0.06)
"""Standard deviation of a fruit's offset from its cluster's centre along x, y, z [m] (the
fruit stays inside the wall)."""
CYCLE_HOME_M = (0.6, 0.4, 0.6)
"""The home (drop) point of the benchmark's and the example's cycles [m]: low, to the side."""
CYCLE_DWELL_S = 0.25
"""Dwell at each fruit of the benchmark's cycles [s] (grasp and detach)."""
CYCLE_APPROACH_M = 0.05
"""Length of the straight approach line of the benchmark's cycles [m]."""

# --- Drives ---------------------------------------------------------------------------------------

DRIVE_PRESETS = ("servo_harmonic",)
"""Two-inertia drive files shipped with agrosim (``--drive NAME``; ``models/drives/NAME.toml``)."""
REAL_DRIVE_PRESET = DRIVE_PRESETS[0]
"""The preset of the reproduction report's real-drive studies."""
REAL_DRIVE_PROFILE: ProfileName = "smooth-jerk"
"""Speed profile of the real-drive studies: the exact feedforward of an elastic joint needs a
reference whose jerk is continuous (c_t = 0 needs the fourth derivative of q)."""
JERK_TIME_S = 0.05
"""Default j_max = a_max / JERK_TIME_S of the S-curves: each jerk phase lasts 50 ms [s]."""
RK4_SUBSTEPS_MAX = 64
"""Most sub-steps the batched engine splits one step into at clip switches (more: chattering)."""
LIMIT_SCALES = (1.0, 3.0, 10.0, 30.0, 100.0, 300.0)
"""Schedule of the paper-limit study: K_p = s·K_p0 and B = B0/s for these s [1]."""

"""Scenarios: the path, the drives and the run length of one simulation; Table 1's presets.

A :class:`Scenario` is a frozen, validated description of what to simulate. Drive stiffness and
damping default to the model file's values (``None`` here means "as in agrorobot.xml"). The drive
is the paper's unless ``drive`` holds a :class:`~agrosim.physics.two_inertia.TwoInertiaDrive`;
then ``stiffness_nm_per_rad`` overrides its k and ``damping_nms_per_rad`` its transmission damping
c_t (the Kelvin–Voigt element's damper), and ``damper`` does not apply.
Every choice's allowed values and default come from :mod:`agrosim.choices`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim import choices
from agrosim.choices import (
    DEFAULT_BRANCH,
    DEFAULT_COMPENSATION,
    DEFAULT_DAMPER,
    DEFAULT_INITIAL,
    DEFAULT_PROFILE,
    DEFAULT_SHAPER,
    DEFAULT_SHAPER_POSE,
    TABLE1_END_M,
    TABLE1_START_M,
    TABLE1_VARIANTS,
    Branch,
    CompensationName,
    DamperReading,
    InitialState,
    ProfileName,
    ShaperName,
    ShaperPose,
)
from agrosim.errors import ScenarioError
from agrosim.model import ArmParameters
from agrosim.physics.two_inertia import TwoInertiaDrive
from agrosim.scenario.path import LinePath, Reference
from agrosim.scenario.profiles import JERK_LIMITED

RATIO = "(a ratio)"
FIGURE_OF_VARIANT = {"I": 2, "II": 3, "III": 4}
"""The paper's figure number of each variant's error plot."""


@dataclass(frozen=True)
class Scenario:
    """One simulation: a straight path of P, the drives, and how long to run after the motion."""

    start_m: tuple[float, float, float] = TABLE1_START_M
    """Start of P (x, y, z) [m]."""
    end_m: tuple[float, float, float] = TABLE1_END_M
    """End of P (x, y, z) [m]."""
    vmax_mps: float = TABLE1_VARIANTS["I"][0]
    """Maximum speed of P [m/s]."""
    amax_mps2: float = TABLE1_VARIANTS["I"][1]
    """Maximum acceleration of P [m/s²]."""
    jmax_mps3: float | None = None
    """Maximum jerk of P [m/s³] for the S-curve profiles; ``None``: a_max / JERK_TIME_S."""
    stiffness_nm_per_rad: float | None = None
    """Drive stiffness k [N·m/rad]; ``None``: the model file's value."""
    damping_nms_per_rad: float | None = None
    """Drive damping coefficient c [N·m·s/rad]; ``None``: the model file's value."""
    damper: DamperReading = DEFAULT_DAMPER
    """Damper reading of the paper's drive: ``absolute`` −c θ̇ or ``relative`` c(θ̇_cmd − θ̇)."""
    drive: TwoInertiaDrive | None = None
    """The drive model: ``None`` for the paper's, or a two-inertia drive (``--drive FILE``)."""
    payload_kg: float = 0.0
    """Point mass at P [kg], merged into link 3; unknown to any command shaping."""
    tail_s: float = choices.TAIL_S
    """Settling time after the motion [s]."""
    branch: Branch = DEFAULT_BRANCH
    """IK branch of eq. (8): ``up`` (printed ``+``) or ``down``."""
    profile: ProfileName = DEFAULT_PROFILE
    """Speed profile along the path: ``trapezoid`` (constant-acceleration ramps) or ``sine``."""
    initial: InitialState = DEFAULT_INITIAL
    """Initial state: at rest in static equilibrium under gravity, or undeflected (θ = θ_cmd)."""
    compensation: CompensationName = DEFAULT_COMPENSATION
    """Drive command shaping (:mod:`agrosim.control.compensation`). The shorthand
    ``shaped[:KIND]`` / ``COMP+shaped[:KIND]`` (:func:`agrosim.choices.split_compensation`) is
    accepted and stored as ``compensation`` and ``shaper``."""
    shaper: ShaperName = DEFAULT_SHAPER
    """Input shaper of the path's time law (:mod:`agrosim.control.shaping`), designed on the
    controller's model; it combines with any compensation."""
    shaper_pose: ShaperPose = DEFAULT_SHAPER_POSE
    """The pose whose modes the shaper is designed for (the segment's end by default)."""
    controller_mass_scale: float = 1.0
    """The controller's link masses and inertias relative to the true ones (model error) [1]."""
    controller_stiffness_scale: float = 1.0
    """The controller's drive stiffness relative to the true one (model error) [1]."""
    feedback_gain: float = choices.FEEDBACK_GAIN
    """γ of the ``feedback`` compensation [1]."""
    name: str = "custom"
    """Label used in reports."""

    def __post_init__(self) -> None:
        comp, kind = choices.split_compensation(self.compensation)
        if kind is not None:
            if self.shaper not in (DEFAULT_SHAPER, kind):
                raise ScenarioError(
                    f"compensation = {self.compensation!r} and shaper = {self.shaper!r} name "
                    "two shapers; give one"
                )
            object.__setattr__(self, "compensation", comp)
            object.__setattr__(self, "shaper", kind)
        object.__setattr__(self, "start_m", _point("start", self.start_m))
        object.__setattr__(self, "end_m", _point("end", self.end_m))
        for label, key, unit, allow_none, allow_zero in [
            ("vmax", "vmax_mps", "m/s", False, False),
            ("amax", "amax_mps2", "m/s²", False, False),
            ("jmax", "jmax_mps3", "m/s³", True, False),
            ("stiffness", "stiffness_nm_per_rad", "N·m/rad", True, False),
            ("damping coefficient", "damping_nms_per_rad", "N·m·s/rad", True, True),
            ("payload", "payload_kg", "kg", False, True),
            ("tail", "tail_s", "s", False, False),
            ("controller mass scale", "controller_mass_scale", RATIO, False, False),
            ("controller stiffness scale", "controller_stiffness_scale", "(a ratio)", False, False),
            ("feedback gain", "feedback_gain", RATIO, False, False),
        ]:
            value = getattr(self, key)
            if value is None and allow_none:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ScenarioError(f"{label} = {value!r} must be a number {_in(unit)}")
            lowest = choices.SCENARIO_LOWER_LIMITS.get(key)
            low = f">= {lowest:g}" if lowest else ">= 0" if allow_zero else "> 0"
            high = choices.SCENARIO_UPPER_LIMITS.get(key)
            if (
                not math.isfinite(value)
                or value < (lowest or 0)
                or (value == 0 and not allow_zero)
                or (high is not None and value > high)
            ):
                limit = f" and <= {high:g}" if high is not None else ""
                raise ScenarioError(
                    f"{label} = {value!r} {unit} is not allowed; it must be finite, {low}{limit}"
                )
        for choice in choices.SCENARIO_CHOICES:
            choice.check(getattr(self, choice.name))
        if not isinstance(self.name, str):
            raise ScenarioError(f"name = {self.name!r} must be a string")
        if not self.name.isprintable():
            raise ScenarioError(
                f"name = {self.name!r} must be one line of printable text (it heads reports)"
            )
        if self.jmax_mps3 is not None and self.profile not in JERK_LIMITED:
            raise ScenarioError(
                f"jmax = {self.jmax_mps3!r} m/s³ applies to the "
                f"{' and '.join(sorted(JERK_LIMITED))} profiles, not to {self.profile}"
            )
        if self.drive is not None and not isinstance(self.drive, TwoInertiaDrive):
            raise ScenarioError(
                f"drive = {self.drive!r} must be a TwoInertiaDrive, or None for the paper's drive"
            )
        self.path  # noqa: B018 -- constructing the path validates it

    @property
    def jerk_limit_mps3(self) -> float | None:
        """The S-curves' jerk limit [m/s³]: the given one, or a_max / JERK_TIME_S."""
        if self.profile not in JERK_LIMITED:
            return None
        if self.jmax_mps3 is not None:
            return float(self.jmax_mps3)
        return float(self.amax_mps2) / choices.JERK_TIME_S

    @property
    def drive_model(self) -> str:
        """``paper`` or ``two-inertia`` (:data:`agrosim.choices.DRIVE`)."""
        return choices.DEFAULT_DRIVE if self.drive is None else self.drive.model

    @property
    def two_inertia_plant(self) -> TwoInertiaDrive | None:
        """The two-inertia drive simulated (``None`` for the paper's drive).

        ``drive`` with its k and c_t overridden by this scenario's stiffness and damping values
        when given.
        """
        if self.drive is None:
            return None
        changes: dict[str, float] = {}
        if self.stiffness_nm_per_rad is not None:
            changes["stiffness_nm_per_rad"] = float(self.stiffness_nm_per_rad)
        if self.damping_nms_per_rad is not None:
            changes["transmission_damping_nms_per_rad"] = float(self.damping_nms_per_rad)
        return self.drive.with_values(**changes) if changes else self.drive

    @property
    def compensation_label(self) -> str:
        """Compensation and shaper in one word, e.g. ``feedforward+shaped:zvd``."""
        return choices.compensation_label(self.compensation, self.shaper)

    @property
    def path(self) -> LinePath:
        """The commanded straight line with its (unshaped) speed profile."""
        return LinePath.with_limits(
            self.start_m,
            self.end_m,
            self.vmax_mps,
            self.amax_mps2,
            self.profile,
            self.jerk_limit_mps3,
        )

    @property
    def motion(self) -> Reference:
        """The commanded motion before any shaping: the path, the joints following it by IK.

        A plan's reference (:attr:`agrosim.plan.Plan.reference`) is this motion, its time law
        shaped when :attr:`shaper` names a shaper.
        """
        return Reference(self.path, self.branch)

    @property
    def duration_s(self) -> float:
        """Motion time T [s] of the unshaped path (a plan's adds its shaper's delay)."""
        return self.path.duration_s

    @property
    def end_time_s(self) -> float:
        """End of the simulated interval of the unshaped path, T + tail [s]."""
        return self.duration_s + self.tail_s

    def drive_parameters(
        self, arm: ArmParameters
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(k, c) per joint [N·m/rad], [N·m·s/rad]: this scenario's values or the model's."""
        k = (
            np.full(3, float(self.stiffness_nm_per_rad))
            if self.stiffness_nm_per_rad is not None
            else np.array(arm.stiffness_nm_per_rad)
        )
        c = (
            np.full(3, float(self.damping_nms_per_rad))
            if self.damping_nms_per_rad is not None
            else np.array(arm.damping_nms_per_rad)
        )
        return k, c

    def check(self, arm: ArmParameters) -> None:
        """Raise :class:`~agrosim.errors.WorkspaceError` if IK cannot follow the whole path."""
        from agrosim.scenario.checks import check_path

        check_path(arm, self)

    def reference(
        self, arm: ArmParameters, t: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Commanded P and joint reference at times ``t`` [s] (:meth:`Reference.at`)."""
        return self.motion.at(arm, t)

    def to_dict(self, arm: ArmParameters | None = None) -> dict[str, Any]:
        """Every parameter with its unit in the key; drive values resolved if ``arm`` is given."""
        d = asdict(self)
        d["drive"] = self.drive_model if self.drive is None else self.drive.to_dict()
        if arm is not None:
            k, c = self.drive_parameters(arm)
            d["stiffness_nm_per_rad"] = k.tolist()
            d["damping_nms_per_rad"] = c.tolist()
        d["start_m"], d["end_m"] = list(self.start_m), list(self.end_m)
        return d


def _in(unit: str) -> str:
    return unit if unit.startswith("(") else f"in {unit}"


def _point(name: str, value: Any) -> tuple[float, float, float]:
    items = value.tolist() if isinstance(value, np.ndarray) else value
    if not isinstance(items, (list, tuple)) or not all(
        isinstance(x, (int, float)) and not isinstance(x, bool) for x in items
    ):  # not True for 1.0, nor "0.3" for 0.3
        raise ScenarioError(f"{name} = {value!r} must be 3 numbers x y z in m")
    try:
        arr = np.asarray(items, dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError(f"{name} = {value!r} must be 3 numbers x y z in m") from None
    if arr.shape != (3,):
        raise ScenarioError(f"{name} = {value!r} must be 3 numbers x y z in m")
    if not np.isfinite(arr).all():
        raise ScenarioError(
            f"{name} = {tuple(arr.tolist())} m is not allowed; coordinates must be finite"
        )
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def variant(name: str, /, **overrides: Any) -> Scenario:
    """Table 1's variant ``I``, ``II`` or ``III`` as a :class:`Scenario`, fields overridable.

    Every field may be overridden, ``name`` (the label, default the variant's) too.
    """
    if not isinstance(name, str) or name not in TABLE1_VARIANTS:
        raise ScenarioError(f"variant {name!r} is unknown; use one of {', '.join(TABLE1_VARIANTS)}")
    vmax, amax = TABLE1_VARIANTS[name]
    return Scenario(**{"vmax_mps": vmax, "amax_mps2": amax, "name": name, **overrides})


SCENARIO_FIELDS = tuple(f.name for f in fields(Scenario))
"""Names of the scenario's fields (the keys of a scenario file, with ``variant``)."""

"""Scenarios: the path, the drives and the run length of one simulation; Table 1's presets.

A :class:`Scenario` is a frozen, validated description of what to simulate. Drive stiffness and
damping default to the model file's values (``None`` here means "as in models/agrorobot.xml").
"""

from __future__ import annotations

import math
import sys
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim.compensation import COMPENSATIONS
from agrosim.drives import DAMPING_READINGS, DEFAULT_DAMPING, DampingReading
from agrosim.errors import ScenarioError
from agrosim.kinematics import Branch, joint_motion
from agrosim.model import ArmParameters
from agrosim.trajectory import PROFILES, LinePath

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

InitialState = Literal["equilibrium", "undeflected"]
INITIAL_STATES: tuple[InitialState, ...] = ("equilibrium", "undeflected")

TABLE1_START_M = (0.5, 0.5, 0.0)
"""Start of P in every variant of Table 1 [m]."""
TABLE1_END_M = (-0.3, 1.25, 1.0)
"""End of P in every variant of Table 1 [m]."""
TABLE1_VARIANTS: dict[str, tuple[float, float]] = {
    "I": (0.371, 1.855),
    "II": (1.855, 9.276),
    "III": (3.710, 18.551),
}
"""Table 1: variant -> (V_max [m/s], a_P [m/s²])."""
DEFAULT_TAIL_S = 0.5
"""Settling time simulated after the motion ends [s]."""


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
    stiffness_nm_per_rad: float | None = None
    """Drive stiffness k [N·m/rad]; ``None``: the model file's value."""
    damping_nms_per_rad: float | None = None
    """Drive damping coefficient c [N·m·s/rad]; ``None``: the model file's value."""
    damping: DampingReading = DEFAULT_DAMPING
    """Damper reading: ``relative`` c(θ̇_cmd − θ̇) or ``absolute`` −c θ̇."""
    tail_s: float = DEFAULT_TAIL_S
    """Settling time after the motion [s]."""
    branch: Branch = "up"
    """IK branch of eq. (8): ``up`` (printed ``+``) or ``down``."""
    profile: str = "trapezoid"
    """Speed profile along the path: ``trapezoid`` (constant-acceleration ramps) or ``sine``."""
    initial: InitialState = "equilibrium"
    """Initial state: at rest in static equilibrium under gravity, or undeflected (θ = θ_cmd)."""
    compensation: str = "none"
    """Drive command shaping (:mod:`agrosim.compensation`): ``none`` (the paper's setup),
    ``static``, ``feedforward`` or ``feedback``."""
    controller_mass_scale: float = 1.0
    """The controller's link masses and inertias relative to the true ones (model error)."""
    controller_stiffness_scale: float = 1.0
    """The controller's drive stiffness relative to the true one (model error)."""
    feedback_gain: float = 4.0
    """γ of the ``feedback`` remedy [1]."""
    name: str = "custom"
    """Label used in reports."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "start_m", _point("start", self.start_m))
        object.__setattr__(self, "end_m", _point("end", self.end_m))
        for label, value, unit, allow_none in [
            ("vmax", self.vmax_mps, "m/s", False),
            ("amax", self.amax_mps2, "m/s²", False),
            ("stiffness", self.stiffness_nm_per_rad, "N·m/rad", True),
            ("damping coefficient", self.damping_nms_per_rad, "N·m·s/rad", True),
            ("tail", self.tail_s, "s", False),
            ("controller mass scale", self.controller_mass_scale, "", False),
            ("controller stiffness scale", self.controller_stiffness_scale, "", False),
            ("feedback gain", self.feedback_gain, "", False),
        ]:
            if value is None and allow_none:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ScenarioError(f"{label} = {value!r} must be a number in {unit}")
            if not math.isfinite(value) or value <= 0:
                raise ScenarioError(
                    f"{label} = {value!r} {unit} is not allowed; it must be finite and > 0"
                )
        _choice("damping", self.damping, DAMPING_READINGS)
        _choice("branch", self.branch, ("up", "down"))
        _choice("initial", self.initial, INITIAL_STATES)
        _choice("profile", self.profile, tuple(PROFILES))
        _choice("compensation", self.compensation, COMPENSATIONS)
        self.path  # noqa: B018 -- constructing the path validates it

    @property
    def path(self) -> LinePath:
        """The commanded straight line with its speed profile."""
        return LinePath(self.start_m, self.end_m, self.vmax_mps, self.amax_mps2, self.profile)

    @property
    def duration_s(self) -> float:
        """Motion time T [s]."""
        return self.path.duration_s

    @property
    def end_time_s(self) -> float:
        """End of the simulated interval, T + tail [s]."""
        return self.duration_s + self.tail_s

    def drive_parameters(
        self, arm: ArmParameters
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(k, c) per joint [N·m/rad], [N·m·s/rad]: this scenario's values or the model's."""
        k = (
            np.full(3, float(self.stiffness_nm_per_rad))
            if self.stiffness_nm_per_rad is not None
            else np.array(arm.stiffness)
        )
        c = (
            np.full(3, float(self.damping_nms_per_rad))
            if self.damping_nms_per_rad is not None
            else np.array(arm.damping)
        )
        return k, c

    def check(self, arm: ArmParameters) -> None:
        """Raise :class:`~agrosim.errors.WorkspaceError` if IK cannot follow the whole path."""
        from agrosim.checks import check_path

        check_path(arm, self)

    def reference(
        self, arm: ArmParameters, t: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Commanded P and joint reference at times ``t`` [s] (IK of the path, eqs 7–9).

        Returns:
            (p [m], q [rad], q̇ [rad/s], q̈ [rad/s²]), each ``t.shape + (3,)``.
        """
        p, v, a = self.path.evaluate(t)
        q, qd, qdd = joint_motion(arm, p, v, a, self.branch)
        return p, q, qd, qdd

    def to_dict(self, arm: ArmParameters | None = None) -> dict[str, Any]:
        """Every parameter with its unit in the key; drive values resolved if ``arm`` is given."""
        d = asdict(self)
        if arm is not None:
            k, c = self.drive_parameters(arm)
            d["stiffness_nm_per_rad"] = k.tolist()
            d["damping_nms_per_rad"] = c.tolist()
        d["start_m"], d["end_m"] = list(self.start_m), list(self.end_m)
        return d


def _point(name: str, value: Any) -> tuple[float, float, float]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError(f"{name} = {value!r} must be 3 numbers x y z in m") from None
    if arr.shape != (3,):
        raise ScenarioError(f"{name} = {value!r} must be 3 numbers x y z in m")
    if not np.isfinite(arr).all():
        raise ScenarioError(
            f"{name} = {tuple(arr.tolist())} m is not allowed; coordinates must be finite"
        )
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _choice(name: str, value: Any, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ScenarioError(f"{name} = {value!r} is unknown; use one of {', '.join(allowed)}")


def variant(name: str, **overrides: Any) -> Scenario:
    """Table 1's variant ``I``, ``II`` or ``III`` as a :class:`Scenario`, fields overridable."""
    if name not in TABLE1_VARIANTS:
        raise ScenarioError(f"variant {name!r} is unknown; use one of {', '.join(TABLE1_VARIANTS)}")
    vmax, amax = TABLE1_VARIANTS[name]
    return Scenario(**{"vmax_mps": vmax, "amax_mps2": amax, "name": name, **overrides})


SCENARIO_KEYS = {f.name for f in fields(Scenario)} | {"variant"}


def read_toml(path: str | Path, kind: str, allowed: set[str]) -> dict[str, Any]:
    """A TOML file's table, its keys checked against ``allowed``.

    Raises:
        ScenarioError: the file cannot be read, is not TOML, or has unknown keys (one line).
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise ScenarioError(f"{kind} file {str(path)!r} cannot be read: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{kind} file {str(path)!r} is not valid TOML: {exc}") from None
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ScenarioError(
            f"{kind} file {str(path)!r} has unknown key(s) {', '.join(unknown)}; "
            f"allowed: {', '.join(sorted(allowed))}"
        )
    return data


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario from a TOML file (keys: the :class:`Scenario` fields, or ``variant``).

    Raises:
        ScenarioError: the file is missing, not valid TOML, has unknown keys or wrong types.
    """
    path = Path(path)
    data = read_toml(path, "scenario", SCENARIO_KEYS)
    for key in ("damping", "branch", "initial", "profile", "compensation", "name", "variant"):
        if key in data and not isinstance(data[key], str):
            raise ScenarioError(
                f"scenario file {str(path)!r}: {key} = {data[key]!r} must be a string"
            )
    if "variant" in data:
        return variant(data.pop("variant"), **data)
    return Scenario(**data)

"""A pick task: the home point, the fruits in visiting order, the dwell, the tolerance, the limits.

The gripper starts at the home point (where fruit is dropped), visits each fruit in turn —
home → fruit 1 → home → fruit 2 → … → home — stays at each for ``dwell_s`` within
``tolerance_m`` of it, and, when ``approach_m`` > 0, makes the last ``approach_m`` of each
approach a straight line towards the fruit along the direction from home to it (the tolerance
applies on that line too). Its joints obey :class:`~agrosim.scenario.trajectories.JointLimits`:
by default 2π rad/s (the paper's range of joint speeds) and the largest joint acceleration and
jerk that Table 1's variant III commands along its path (:func:`default_limits`).

A task file is TOML with a ``[task]`` table (the fields of :class:`PickTask` but ``limits``) and
an optional ``[limits]`` table (``joint_speed_rad_per_s``, ``joint_acceleration_rad_per_s2``,
``joint_jerk_rad_per_s3``, each one number or three). Every point, and every approach line, is
checked against the arm (:meth:`PickTask.check`) before anything is planned.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agrosim import choices
from agrosim.choices import BRANCH, DEFAULT_BRANCH, JOINT_SPEED_LIMIT_RAD_S, Branch
from agrosim.errors import AgrosimError, ScenarioError, WorkspaceError
from agrosim.model import ArmParameters
from agrosim.physics.kinematics import format_point
from agrosim.scenario.checks import check_line, check_point
from agrosim.scenario.files import read_toml
from agrosim.scenario.path import LinePath
from agrosim.scenario.scenario import _point, variant
from agrosim.scenario.trajectories import JointLimits, Triple, per_joint

Array = NDArray[np.float64]
Point = tuple[float, float, float]
TASK_KEYS = ("home_m", "fruits_m", "dwell_s", "tolerance_m", "approach_m", "branch")
"""Keys of a task file's ``[task]`` table (the first four are required)."""
LIMIT_KEYS = ("joint_speed_rad_per_s", "joint_acceleration_rad_per_s2", "joint_jerk_rad_per_s3")
"""Keys of a task file's optional ``[limits]`` table."""
MIN_FRUIT_DISTANCE_M = 1e-3
"""A fruit closer than this to the home point, or an approach shorter than it, is refused [m]."""


@functools.lru_cache(maxsize=8)
def default_limits(arm: ArmParameters) -> JointLimits:
    """2π rad/s, and the largest |θ̈_j|, |θ⃛_j| that variant III commands along its path.

    The path is Table 1's with the profile :data:`~agrosim.choices.CYCLE_LIMITS_PROFILE`, sampled
    at :data:`~agrosim.choices.CYCLE_LIMITS_SAMPLES` times inside each smooth piece; θ̈ is exact
    (eqs 7–9 differentiated), θ⃛ its central difference with step
    :data:`~agrosim.choices.CYCLE_JERK_STEP_S`.
    """
    ref = variant(choices.CYCLE_LIMITS_VARIANT, profile=choices.CYCLE_LIMITS_PROFILE).motion
    h = choices.CYCLE_JERK_STEP_S
    edges = (0.0, *ref.breakpoints_s)
    acc, jerk = np.zeros(3), np.zeros(3)
    for lo, hi in itertools.pairwise(edges):
        t = np.linspace(lo + 2 * h, hi - 2 * h, choices.CYCLE_LIMITS_SAMPLES)
        _, _, _, qdd = ref.at(arm, t)
        _, _, _, before = ref.at(arm, t - h)
        _, _, _, after = ref.at(arm, t + h)
        acc = np.maximum(acc, np.abs(qdd).max(axis=0))
        jerk = np.maximum(jerk, np.abs((after - before) / (2 * h)).max(axis=0))
    speed = (JOINT_SPEED_LIMIT_RAD_S,) * 3
    return JointLimits(speed, tuple(acc.tolist()), tuple(jerk.tolist()))  # type: ignore[arg-type]


def _positive(name: str, value: Any, unit: str, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{name} = {value!r} must be a number in {unit}")
    v = float(value)
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        low = ">= 0" if allow_zero else "> 0"
        raise ScenarioError(
            f"{name} = {value!r} {unit} is not allowed; it must be finite and {low}"
        )
    return v


@dataclass(frozen=True)
class PickTask:
    """What a pick cycle must do (validated on construction; :meth:`check` against an arm)."""

    home_m: Point
    """The home (drop) point: where each cycle starts and ends (x, y, z) [m]."""
    fruits_m: tuple[Point, ...]
    """The fruits, in visiting order (x, y, z) [m]."""
    dwell_s: float
    """How long the gripper stays at each fruit [s]."""
    tolerance_m: float
    """Largest ‖Δp‖ allowed during each dwell and on each approach line [m]."""
    approach_m: float = 0.0
    """Length of the straight final part of each approach [m] (0: none)."""
    branch: Branch = DEFAULT_BRANCH
    """IK branch of eq. (8) at every fruit, approach line and the home point."""
    joint_speed_rad_per_s: float | Triple | None = None
    """|θ̇_j| limit, one value or three [rad/s]; ``None``: the default (:func:`default_limits`)."""
    joint_acceleration_rad_per_s2: float | Triple | None = None
    """|θ̈_j| limit, one value or three [rad/s²]; ``None``: the default."""
    joint_jerk_rad_per_s3: float | Triple | None = None
    """|θ⃛_j| limit, one value or three [rad/s³]; ``None``: the default."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "home_m", _point("home_m", self.home_m))
        fruits = self.fruits_m
        if not isinstance(fruits, (list, tuple)) or not fruits:
            raise ScenarioError(
                f"fruits_m = {fruits!r} must be a list of at least one point [x, y, z] in m"
            )
        object.__setattr__(
            self,
            "fruits_m",
            tuple(_point(f"fruits_m[{i}]", p) for i, p in enumerate(fruits, 1)),
        )
        object.__setattr__(self, "dwell_s", _positive("dwell_s", self.dwell_s, "s"))
        object.__setattr__(self, "tolerance_m", _positive("tolerance_m", self.tolerance_m, "m"))
        object.__setattr__(
            self, "approach_m", _positive("approach_m", self.approach_m, "m", allow_zero=True)
        )
        BRANCH.check(self.branch)
        for key, unit in zip(LIMIT_KEYS, ("rad/s", "rad/s²", "rad/s³"), strict=True):
            value = getattr(self, key)
            if value is not None:
                object.__setattr__(self, key, per_joint(key, value, unit))
        home = np.asarray(self.home_m)
        for i, f in enumerate(self.fruits_m, 1):
            d = float(np.linalg.norm(np.subtract(f, home)))
            if d < MIN_FRUIT_DISTANCE_M:
                raise ScenarioError(
                    f"fruit {i} at {format_point(np.asarray(f))} m is {d:.3g} m from the home "
                    f"point; it must be at least {MIN_FRUIT_DISTANCE_M:g} m away"
                )
            if self.approach_m and self.approach_m > d - MIN_FRUIT_DISTANCE_M:
                raise ScenarioError(
                    f"approach_m = {self.approach_m:g} m is longer than fruit {i}'s distance "
                    f"from home ({d:.6g} m) allows; keep it below {d - MIN_FRUIT_DISTANCE_M:.6g} m"
                )

    @property
    def n_fruits(self) -> int:
        """The number of fruits."""
        return len(self.fruits_m)

    def standoff_m(self, i: int) -> Point:
        """Where fruit ``i``'s (0-based) approach line starts [m].

        ``approach_m`` before the fruit on the line from home to it (the fruit itself when there
        is no approach line).
        """
        f, h = np.asarray(self.fruits_m[i]), np.asarray(self.home_m)
        u = (f - h) / np.linalg.norm(f - h)
        s = f - self.approach_m * u
        return (float(s[0]), float(s[1]), float(s[2]))

    def approach_line(self, i: int) -> LinePath | None:
        """Fruit ``i``'s approach line (geometry only: a nominal profile), or ``None``."""
        if not self.approach_m:
            return None
        return LinePath.with_limits(self.standoff_m(i), self.fruits_m[i], 1.0, 1.0)

    def limits_for(self, arm: ArmParameters) -> JointLimits:
        """The task's limits, each one not given taken from :func:`default_limits` of ``arm``."""
        given = {k: getattr(self, k) for k in LIMIT_KEYS}
        if any(v is None for v in given.values()):
            d = default_limits(arm.geometry()).to_dict()
            given = {k: v if v is not None else tuple(d[k]) for k, v in given.items()}
        return JointLimits(*given.values())

    @property
    def default_limit_keys(self) -> tuple[str, ...]:
        """The limits this task leaves to their defaults."""
        return tuple(k for k in LIMIT_KEYS if getattr(self, k) is None)

    def check(self, arm: ArmParameters) -> None:
        """Raise :class:`WorkspaceError` naming the first point or line the arm cannot follow.

        Every point must be reachable, off the base axis and away from singular poses; IK must
        follow every approach line.
        """
        _check_named(arm, "the home point", self.home_m)
        for i, f in enumerate(self.fruits_m):
            _check_named(arm, f"fruit {i + 1}", f)
            line = self.approach_line(i)
            if line is None:
                continue
            _check_named(arm, f"fruit {i + 1}'s approach start", line.start_m)
            try:
                check_line(arm, line)
            except WorkspaceError as exc:
                raise WorkspaceError(
                    f"fruit {i + 1}'s approach line from {format_point(np.asarray(line.start_m))}"
                    f" to {format_point(np.asarray(f))} m: {exc}"
                ) from None

    def to_dict(self, arm: ArmParameters | None = None) -> dict[str, Any]:
        """The task with units in its keys; the limits resolved if ``arm`` is given."""
        limits = (
            {k: getattr(self, k) for k in LIMIT_KEYS}
            if arm is None
            else self.limits_for(arm).to_dict()
        )
        return {
            "home_m": list(self.home_m),
            "fruits_m": [list(f) for f in self.fruits_m],
            "dwell_s": self.dwell_s,
            "tolerance_m": self.tolerance_m,
            "approach_m": self.approach_m,
            "branch": self.branch,
            "limits": limits,
            "default_limits": list(self.default_limit_keys),
        }

    def with_fruits(self, fruits: tuple[Point, ...]) -> PickTask:
        """The same task with other fruits."""
        return replace(self, fruits_m=fruits)


def _check_named(arm: ArmParameters, name: str, p: Point) -> None:
    try:
        check_point(arm, p)
    except WorkspaceError as exc:
        raise WorkspaceError(f"{name}: {exc}") from None


def load_task(path: str | Path) -> PickTask:
    """Read a task file (``[task]`` and an optional ``[limits]`` table).

    Raises:
        ScenarioError: the file cannot be read, is not TOML, or has unknown keys or bad values
            (one line naming the file and the key).
    """
    path = Path(path)
    data = read_toml(path, "task", {"task", "limits"})
    where = f"task file {str(path)!r}"
    try:
        task = data.get("task")
        if not isinstance(task, dict):
            raise ScenarioError(f"a [task] table with {', '.join(TASK_KEYS[:4])} is required")
        unknown = sorted(set(task) - set(TASK_KEYS))
        if unknown:
            raise ScenarioError(
                f"[task] has unknown key(s) {', '.join(unknown)}; allowed: {', '.join(TASK_KEYS)}"
            )
        missing = [k for k in TASK_KEYS[:4] if k not in task]
        if missing:
            raise ScenarioError(f"[task] needs {', '.join(missing)}")
        if "branch" in task and not isinstance(task["branch"], str):
            raise ScenarioError(f"branch = {task['branch']!r} must be a string")
        limits: dict[str, Any] = {}
        if "limits" in data:
            table = data["limits"]
            if not isinstance(table, dict):
                raise ScenarioError("[limits] must be a table")
            unknown = sorted(set(table) - set(LIMIT_KEYS))
            if unknown:
                raise ScenarioError(
                    f"[limits] has unknown key(s) {', '.join(unknown)}; allowed: "
                    f"{', '.join(LIMIT_KEYS)}"
                )
            limits = table
        return PickTask(**task, **limits)
    except AgrosimError as exc:
        raise type(exc)(f"{where}: {exc}") from None


def canopy_fruits(
    n: int = choices.CANOPY_FRUITS, seed: int = choices.CANOPY_SEED
) -> tuple[Point, ...]:
    """``n`` canopy-like fruit positions, seeded, in picking order [m].

    :data:`~agrosim.choices.CANOPY_CLUSTERS` cluster centres drawn uniformly in the fruiting
    wall :data:`~agrosim.choices.CANOPY_WALL_M`; each fruit hangs at a random cluster, offset by
    a normal draw with the spreads :data:`~agrosim.choices.CANOPY_SPREAD_M`, clipped to the
    wall. The order is the one a picker would follow along the row: by x, in bands of
    10 cm, then by height.
    """
    rng = np.random.default_rng(seed)
    lo = np.array([r[0] for r in choices.CANOPY_WALL_M])
    hi = np.array([r[1] for r in choices.CANOPY_WALL_M])
    centres = rng.uniform(lo, hi, size=(choices.CANOPY_CLUSTERS, 3))
    which = rng.integers(0, choices.CANOPY_CLUSTERS, size=n)
    pts = centres[which] + rng.normal(0.0, choices.CANOPY_SPREAD_M, size=(n, 3))
    pts = np.clip(pts, lo, hi)
    order = np.lexsort((pts[:, 2], np.floor(pts[:, 0] / CANOPY_BAND_M)))
    return tuple((float(p[0]), float(p[1]), float(p[2])) for p in pts[order])


CANOPY_BAND_M = 0.1
"""Width of the bands along the row in which :func:`canopy_fruits` orders the fruit [m]."""


def canopy_task(
    tolerance_m: float,
    n: int = choices.CANOPY_FRUITS,
    seed: int = choices.CANOPY_SEED,
    approach_m: float = choices.CYCLE_APPROACH_M,
) -> PickTask:
    """The benchmark's task: :func:`canopy_fruits` from the home point, its dwell and approach."""
    return PickTask(
        choices.CYCLE_HOME_M, canopy_fruits(n, seed), choices.CYCLE_DWELL_S, tolerance_m, approach_m
    )

"""The one exception family of agrosim.

Every error a user can cause (a point out of reach, a bad speed, a malformed file) is raised as an
:class:`AgrosimError` whose message is one line naming the bad value, the allowed range and, where
it helps, what to do. The command line prints that line and exits with code 2.
"""

from __future__ import annotations


class AgrosimError(Exception):
    """Base class of every error agrosim raises on bad input or a failed run."""


class ModelError(AgrosimError):
    """The model file is missing, malformed, or not the arm agrosim expects."""


class WorkspaceError(AgrosimError):
    """A point is outside the reachable workspace, or at a pose where IK is undefined."""


class ScenarioError(AgrosimError):
    """A scenario parameter is out of its allowed range or of the wrong type."""


class DriveError(ScenarioError):
    """A drive parameter or drive file is invalid, or the drive cannot hold the arm."""


class SimulationError(AgrosimError):
    """A simulation diverged or MuJoCo raised a warning."""


class LimitError(AgrosimError):
    """A run would exceed a limit (memory, steps) or needs a setting changed (its step).

    ``setting`` names what to change — ``"memory"``, ``"adaptive_steps"``, ``"timestep"`` — so
    that the command line can say which of its flags does it; ``value`` is what would do (the
    memory or steps needed, the largest step allowed).
    """

    def __init__(self, message: str, setting: str, value: float | None = None) -> None:
        super().__init__(message)
        self.setting = setting
        self.value = value

    def __reduce__(self) -> tuple[type[LimitError], tuple[str, str, float | None]]:
        # pickled whole (a second process raises it again here): message, setting and value
        return (type(self), (str(self), self.setting, self.value))

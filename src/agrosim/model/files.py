"""The model files shipped with agrosim, and compiling one into a MuJoCo model.

The files are package data (``agrosim/model/data``), so an installed wheel finds them wherever it
is installed; the repository's ``models/`` folder links to the same files. MuJoCo is imported only
when a file is compiled, so that finding and checking a model path costs nothing.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import TYPE_CHECKING

from agrosim.errors import ModelError

if TYPE_CHECKING:
    import mujoco

DATA_DIR = Path(__file__).resolve().parent / "data"
"""Folder that holds ``agrorobot.xml`` (the arm) and ``scene.xml`` (the arm on a floor)."""
ARM_FILE = "agrorobot.xml"
SCENE_FILE = "scene.xml"
DRIVES_DIR = DATA_DIR / "drives"
"""Folder of the shipped two-inertia drive files (``models/drives`` links to it)."""


def drive_preset_path(name: str) -> Path:
    """Path of the shipped drive file ``name`` (a value of :data:`agrosim.choices.DRIVE_PRESETS`).

    Raises:
        ModelError: no drive file of that name is shipped.
    """
    from agrosim.choices import DRIVE_PRESETS

    if name not in DRIVE_PRESETS:
        raise ModelError(f"drive preset {name!r} is unknown; use one of {', '.join(DRIVE_PRESETS)}")
    return DRIVES_DIR / f"{name}.toml"


def model_path(name: str = ARM_FILE) -> Path:
    """Path of a model file shipped with agrosim; ``$AGROSIM_MODEL`` overrides the arm's file."""
    if name == ARM_FILE and os.environ.get("AGROSIM_MODEL"):
        return Path(os.environ["AGROSIM_MODEL"])
    return DATA_DIR / name


def resolve(path: str | Path | None) -> Path:
    """The arm's model file: ``path``, or the shipped one; checked to be a readable file.

    Raises:
        ModelError: the path is empty, does not exist or is not a file (one line, naming it).
    """
    if path is not None and str(path).strip() == "":
        raise ModelError("model file '' is empty; give the MJCF file of the arm")
    p = Path(path) if path is not None else model_path()
    if p.is_dir():
        raise ModelError(f"model {str(p)!r} is a folder; give the MJCF file of the arm")
    if not p.is_file():
        raise ModelError(f"model file {str(p)!r} does not exist; give an MJCF file of the arm")
    return p


def load_mujoco(path: str | Path | None = None) -> mujoco.MjModel:
    """Compile an MJCF file into an ``MjModel``.

    Args:
        path: MJCF file; default the shipped ``agrorobot.xml``.

    Raises:
        ModelError: the file is missing or MuJoCo cannot compile it (one line, MuJoCo's reason).
    """
    import mujoco

    p = resolve(path)
    try:
        return mujoco.MjModel.from_xml_path(str(p))
    except ValueError as exc:
        reason = " ".join(str(exc).split())
        raise ModelError(f"model file {str(p)!r} is not valid MJCF: {reason}") from None


@functools.lru_cache(maxsize=16)
def _compiled(path: str, stamp: tuple[int, int]) -> mujoco.MjModel:
    return load_mujoco(path)


def compiled(path: str | Path | None = None) -> mujoco.MjModel:
    """The compiled model of ``path``, compiled once per file version; do not edit it in place.

    Compiling costs milliseconds and copying (``copy.copy``) microseconds, so callers that edit a
    model copy this one.
    """
    p = resolve(path)
    st = p.stat()
    return _compiled(str(p.resolve()), (st.st_mtime_ns, st.st_size))

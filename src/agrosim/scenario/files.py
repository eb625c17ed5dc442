"""Scenario and drive files: TOML read with one-line errors, and what is built from them."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from agrosim.choices import DEFAULT_DRIVE, DRIVE_PRESETS, SCENARIO_CHOICES
from agrosim.errors import DriveError, ScenarioError
from agrosim.physics.two_inertia import DRIVE_KEYS, MODEL, TwoInertiaDrive
from agrosim.scenario.scenario import SCENARIO_FIELDS, Scenario, variant

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def read_toml(
    path: str | Path,
    kind: str,
    allowed: set[str] | frozenset[str],
    error: type[ScenarioError] = ScenarioError,
) -> dict[str, Any]:
    """A TOML file's top-level table, its keys checked against ``allowed``.

    Raises:
        ScenarioError: the file cannot be read, is not UTF-8, is not TOML, or has unknown keys
            (one line naming the file); raised as ``error``, a subclass.
    """
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except IsADirectoryError:
        raise error(f"{kind} file {str(path)!r} is a folder; give a TOML file") from None
    except OSError as exc:
        raise error(f"{kind} file {str(path)!r} cannot be read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise error(
            f"{kind} file {str(path)!r} is not UTF-8 text (byte {exc.start}); save it as UTF-8"
        ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        reason = " ".join(str(exc).split())
        raise error(f"{kind} file {str(path)!r} is not valid TOML: {reason}") from None
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        raise error(
            f"{kind} file {str(path)!r} has unknown key(s) {', '.join(unknown)}; "
            f"allowed: {', '.join(sorted(allowed))}"
        )
    return data


def load_drive(path: str | Path) -> TwoInertiaDrive:
    """Read a two-inertia drive from a TOML file with one ``[drive]`` table.

    The table holds ``model = "two-inertia"`` and exactly the keys of
    :data:`~agrosim.physics.two_inertia.DRIVE_KEYS`, each a number or a list of three numbers
    (the shipped presets, ``models/drives/*.toml``, are examples with every number sourced).

    Raises:
        DriveError: the file is unreadable, not UTF-8, not TOML, has other content, unknown or
            missing keys, or a value out of range (one line naming the file).
    """
    where = f"drive file {str(Path(path))!r}"
    table = read_toml(path, "drive", {"drive"}, DriveError).get("drive")
    if not isinstance(table, dict):
        raise DriveError(f"{where} has no [drive] table")
    allowed = {"model", *DRIVE_KEYS}
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise DriveError(
            f"{where} has unknown key(s) {', '.join(unknown)} in [drive]; "
            f"allowed: {', '.join(sorted(allowed))}"
        )
    missing = [key for key in ("model", *DRIVE_KEYS) if key not in table]
    if missing:
        raise DriveError(f"{where} misses key(s) {', '.join(missing)} in [drive]")
    if table["model"] != MODEL:
        raise DriveError(f"{where}: model = {table['model']!r} is unknown; use {MODEL!r}")
    try:
        return TwoInertiaDrive(**{key: table[key] for key in DRIVE_KEYS})
    except DriveError as exc:
        raise DriveError(f"{where}: {exc}") from None


def resolve_drive(spec: str | Path) -> TwoInertiaDrive | None:
    """The drive that ``--drive`` names: ``paper`` (``None``), a shipped preset, or a drive file.

    Raises:
        DriveError: not a preset and not a readable drive file (one line).
    """
    from agrosim.model import drive_preset_path

    text = str(spec)
    if text == DEFAULT_DRIVE:
        return None
    if text in DRIVE_PRESETS:
        return load_drive(drive_preset_path(text))
    if not Path(text).exists():
        raise DriveError(
            f"drive {text!r} is not {DEFAULT_DRIVE!r}, a preset ({', '.join(DRIVE_PRESETS)}) "
            f"or an existing drive file (FILE.toml with a [drive] table, model = {MODEL!r})"
        )
    return load_drive(text)


SCENARIO_KEYS = frozenset(SCENARIO_FIELDS) | {"variant"}
_STRING_KEYS = (*(c.name for c in SCENARIO_CHOICES), "name", "variant", "drive")


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario from a TOML file (keys: the :class:`Scenario` fields, or ``variant``).

    Raises:
        ScenarioError: the file is missing, not valid TOML, has unknown keys or wrong types.
    """
    if str(path).strip() == "":
        raise ScenarioError("scenario file '' is empty; give a TOML file")
    path = Path(path)
    data = read_toml(path, "scenario", SCENARIO_KEYS)
    for key in _STRING_KEYS:
        if key in data and not isinstance(data[key], str):
            raise ScenarioError(
                f"scenario file {str(path)!r}: {key} = {data[key]!r} must be a string"
            )
    try:
        if "drive" in data:  # a relative drive file is found beside the scenario file
            spec = data["drive"]
            beside = path.parent / spec
            data["drive"] = resolve_drive(beside if beside.is_file() else spec)
        if "variant" in data:  # the variant is the base; the file's other keys override it
            return variant(data.pop("variant"), **data)
        return Scenario(**data)
    except ScenarioError as exc:
        raise ScenarioError(f"scenario file {str(path)!r}: {exc}") from None

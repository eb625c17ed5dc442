"""Scenario files: TOML read with one-line errors, and a scenario built from one."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from agrosim.choices import SCENARIO_CHOICES
from agrosim.errors import ScenarioError
from agrosim.scenario.scenario import SCENARIO_FIELDS, Scenario, variant

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def read_toml(path: str | Path, kind: str, allowed: set[str] | frozenset[str]) -> dict[str, Any]:
    """A TOML file's top-level table, its keys checked against ``allowed``.

    Raises:
        ScenarioError: the file cannot be read, is not UTF-8, is not TOML, or has unknown keys
            (one line naming the file).
    """
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except IsADirectoryError:
        raise ScenarioError(f"{kind} file {str(path)!r} is a folder; give a TOML file") from None
    except OSError as exc:
        raise ScenarioError(f"{kind} file {str(path)!r} cannot be read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"{kind} file {str(path)!r} is not UTF-8 text (byte {exc.start}); save it as UTF-8"
        ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{kind} file {str(path)!r} is not valid TOML: {exc}") from None
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        raise ScenarioError(
            f"{kind} file {str(path)!r} has unknown key(s) {', '.join(unknown)}; "
            f"allowed: {', '.join(sorted(allowed))}"
        )
    return data


SCENARIO_KEYS = frozenset(SCENARIO_FIELDS) | {"variant"}
_STRING_KEYS = (*(c.name for c in SCENARIO_CHOICES), "name", "variant")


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
        if "variant" in data:  # the variant is the base; the file's other keys override it
            return variant(data.pop("variant"), **data)
        return Scenario(**data)
    except ScenarioError as exc:
        raise ScenarioError(f"scenario file {str(path)!r}: {exc}") from None

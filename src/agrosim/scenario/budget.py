"""What a run may use: the memory and step limits, and the one-line refusal above them.

Every command estimates, before allocating, what it will need (integration steps, samples,
buffers, frames) and calls :func:`check_memory` or :func:`check_steps`; above the limit it is
refused with one line that says what it would need and how to raise the limit. The limits are
:data:`agrosim.choices.MAX_MEMORY_BYTES` and :data:`~agrosim.choices.MAX_ADAPTIVE_STEPS`,
overridden by the environment (:data:`~agrosim.choices.MAX_MEMORY_ENV`,
:data:`~agrosim.choices.MAX_ADAPTIVE_STEPS_ENV`) or, for a block of code, by :func:`limits`
(the command line's ``--max-memory`` and ``--max-steps``). Standard library only: the command
line reads sizes here before any heavy import.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from agrosim import choices
from agrosim.errors import LimitError, ScenarioError

FLOAT_BYTES = 8
"""Size of one float64 [bytes]."""

_UNITS = {"": 1, "k": 1e3, "m": 1e6, "g": 1e9, "t": 1e12, "ki": 2**10, "mi": 2**20, "gi": 2**30}
_UNITS["ti"] = 2**40


@dataclass(frozen=True)
class Limits:
    """The limits in force."""

    memory_bytes: int
    """Largest estimated allocation of one run [bytes]."""
    adaptive_steps: int
    """Largest predicted step count of one adaptive integration."""
    kernel_threads: int | None = None
    """Threads of the compiled kernels where an engine sets none (``None``: numba's default,
    every core); a study with a second process beside it gives each process half."""
    memory_share: float = 1.0
    """The share of :attr:`memory_bytes` this process may use: ½ for each of a study's two
    processes (:mod:`agrosim.studies.beside`), so that together they stay within the limit."""


_override: dict[str, float] = {}


def parse_size(text: str) -> int:
    """Bytes of a size such as ``2G``, ``512M``, ``1.5GiB`` or ``100000``.

    k, M, G, T are powers of 1000; Ki, Mi, Gi, Ti of 1024; a trailing ``B`` is optional.

    Raises:
        ScenarioError: not a positive size (one line naming it).
    """
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([kKmMgGtT]i?)?[bB]?\s*", text)
    if not m:
        raise ScenarioError(
            f"memory size {text!r} is not a size; give bytes or a number with k, M, G, T "
            "(e.g. 4G, 512M, 1.5GiB)"
        )
    value = float(m.group(1)) * _UNITS[(m.group(2) or "").lower()]
    if not math.isfinite(value):
        raise ScenarioError(f"memory size {text!r} is not finite; give a size such as 4G")
    if value < 1:
        raise ScenarioError(f"memory size {text!r} must be at least 1 byte")
    return int(value)


def parse_steps(text: str) -> int:
    """A positive whole number of steps (``100000``, ``1e6``).

    Raises:
        ScenarioError: not a whole number ≥ 1.
    """
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value >= 1 and value == int(value)):
        raise ScenarioError(f"step limit {text!r} must be a whole number ≥ 1")
    return int(value)


def format_bytes(n: float) -> str:
    """``n`` bytes as a short figure in powers of 1024 (``2 GiB``, ``320 MiB``).

    :func:`parse_size` reads it back.
    """
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"


def current() -> Limits:
    """The limits in force.

    Those set by :func:`limits`, else the environment's, else :mod:`agrosim.choices`'s.

    Raises:
        ScenarioError: an environment variable holds no valid value (naming it).
    """
    memory = _override.get("memory_bytes")
    if memory is None:
        text = os.environ.get(choices.MAX_MEMORY_ENV, "").strip()
        memory = _from_env(choices.MAX_MEMORY_ENV, text, parse_size, choices.MAX_MEMORY_BYTES)
    steps = _override.get("adaptive_steps")
    if steps is None:
        text = os.environ.get(choices.MAX_ADAPTIVE_STEPS_ENV, "").strip()
        steps = _from_env(
            choices.MAX_ADAPTIVE_STEPS_ENV, text, parse_steps, choices.MAX_ADAPTIVE_STEPS
        )
    threads = _override.get("kernel_threads")
    share = float(_override.get("memory_share", 1.0))
    return Limits(int(memory), int(steps), None if threads is None else int(threads), share)


def _from_env(name: str, text: str, parse: Callable[[str], int], default: int) -> int:
    if not text:
        return default
    try:
        return int(parse(text))
    except ScenarioError as exc:
        raise ScenarioError(f"${name}: {exc}") from None


@contextlib.contextmanager
def limits(
    memory_bytes: int | None = None,
    adaptive_steps: int | None = None,
    kernel_threads: int | None = None,
    memory_share: float | None = None,
) -> Iterator[Limits]:
    """Use these limits inside the block (``None`` keeps the one in force)."""
    saved = dict(_override)
    if memory_bytes is not None:
        _override["memory_bytes"] = int(memory_bytes)
    if adaptive_steps is not None:
        _override["adaptive_steps"] = int(adaptive_steps)
    if kernel_threads is not None:
        _override["kernel_threads"] = int(kernel_threads)
    if memory_share is not None:
        _override["memory_share"] = float(memory_share)
    try:
        yield current()
    finally:
        _override.clear()
        _override.update(saved)


def format_count(n: float) -> str:
    """A count for a message: ``12,345`` up to a billion, ``1.23e+15`` beyond."""
    return f"{n:,.0f}" if n < 1e9 else f"{n:.3g}"


def check_memory(need_bytes: float, what: str) -> None:
    """Refuse (before allocating) a run estimated to need more memory than the limit.

    Args:
        need_bytes: The estimate [bytes].
        what: What needs it, with the numbers the estimate comes from (steps, samples, frames).

    Raises:
        LimitError: above the limit (``setting`` = ``"memory"``).
    """
    limits = current()
    limit, share = limits.memory_bytes, limits.memory_share
    if need_bytes > share * limit:
        part = "" if share == 1 else f"{share:.0%} of "
        why = "" if share == 1 else " (the study runs in two processes, each with its share)"
        raise LimitError(
            f"{what} would need about {format_bytes(need_bytes)} of memory, above {part}the "
            f"limit of {format_bytes(limit)}{why}",
            "memory",
            need_bytes / share,  # the limit that would do
        )


def check_steps(need_steps: float, what: str) -> None:
    """Refuse an adaptive integration predicted to need more steps than the limit.

    Raises:
        LimitError: above the limit (``setting`` = ``"adaptive_steps"``).
    """
    limit = current().adaptive_steps
    if need_steps > limit:
        raise LimitError(
            f"{what} would need about {need_steps:.3g} adaptive steps, above the limit of "
            f"{limit:,}",
            "adaptive_steps",
            need_steps,
        )


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity, else the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def check_threads(n: object, what: str = "threads") -> int:
    """``n`` threads, checked to be a whole number from 1 to :func:`available_cores`.

    More threads than cores only make compute-bound rollouts and kernels slower (and each
    rollout thread holds its own ``MjData``), so they are refused.

    Raises:
        ScenarioError: not a whole number in range (one line naming the range).
    """
    cores = available_cores()
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= cores:
        raise ScenarioError(
            f"{what} = {n!r} is not allowed; use a whole number from 1 to {cores} (the cores "
            "this process may use)"
        )
    return n

"""Running the command line in a fresh process, as a user does, and judging what it printed."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

HEAVY = ("mujoco", "pinocchio", "numba", "dask", "matplotlib", "scipy")
"""Modules an argument error must not have imported."""
ADDRESS_SPACE = 6 * 1024**3
"""Address space of a CLI process in tests that must not allocate [bytes]: a run that tried to
allocate what it was refused for would fail with MemoryError instead of the refusal."""


def env(**extra: str) -> dict[str, str]:
    """This process's environment without MUJOCO_GL and the limits, plus ``extra``."""
    drop = ("MUJOCO_GL", "AGROSIM_MAX_MEMORY", "AGROSIM_MAX_STEPS", "AGROSIM_TRACEBACK")
    return {**{k: v for k, v in os.environ.items() if k not in drop}, **extra}


def _capped() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))


def run(
    *args: str,
    cwd: Path | None = None,
    capped: bool = False,
    preexec: Callable[[], None] | None = None,
    timeout: float = 600,
    **extra_env: str,
) -> subprocess.CompletedProcess[str]:
    """``agrosim ARGS`` in a fresh process; ``capped`` limits its address space."""
    return subprocess.run(
        [sys.executable, "-m", "agrosim", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env(**extra_env),
        preexec_fn=preexec or (_capped if capped else None),
        timeout=timeout,
        check=False,
    )


def assert_one_line_error(r: subprocess.CompletedProcess[str], needle: str) -> str:
    """Exit 2, one line on stderr starting ``agrosim: error:`` and containing ``needle``."""
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("agrosim: error: "), lines[0]
    assert needle in lines[0], lines[0]
    assert "Traceback" not in r.stderr
    return lines[0]


_IMPORTS = """
import sys
from agrosim.cli import main
try:
    code = main(sys.argv[1:])
except SystemExit as exc:  # argparse's own errors
    code = exc.code
heavy = sorted({m.split(".")[0] for m in sys.modules} & set(%r))
print("HEAVY:" + ",".join(heavy))
sys.exit(code)
"""


def heavy_imports_of(*args: str) -> tuple[subprocess.CompletedProcess[str], list[str]]:
    """Run ``main(ARGS)`` in a fresh interpreter; the heavy modules it imported."""
    r = subprocess.run(
        [sys.executable, "-c", _IMPORTS % (HEAVY,), *args],
        capture_output=True,
        text=True,
        env=env(),
        check=False,
    )
    line = next(x for x in r.stdout.splitlines() if x.startswith("HEAVY:"))
    return r, [m for m in line[len("HEAVY:") :].split(",") if m]

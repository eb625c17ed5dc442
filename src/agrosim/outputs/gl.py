"""Choosing MuJoCo's offscreen OpenGL backend, before MuJoCo is imported.

MuJoCo fixes its backend (``MUJOCO_GL``) when it is first imported, so this module imports only
the standard library (and :mod:`agrosim.outputs.files`, which does too): the command line picks a
backend here, then imports the renderer. A backend is tried in a child process (MuJoCo cannot
switch in this one); signals are held off while the child starts, and it is killed if this
process is interrupted or terminated while it runs (the command line turns SIGTERM into an
exception), so no probe outlives its parent.
"""

from __future__ import annotations

import os
import subprocess
import sys

from agrosim.choices import DEFAULT_GL_BACKENDS, GL_BACKEND
from agrosim.errors import AgrosimError

BACKENDS = DEFAULT_GL_BACKENDS
"""Offscreen OpenGL backends tried in order when ``MUJOCO_GL`` is not set."""
PROBE_TIMEOUT_S = 60.0
"""Longest a backend probe may take [s] (it imports MuJoCo and renders 16 × 16 pixels)."""
INSTALL = (
    "install Debian's libegl1 and libgl1-mesa-dri (EGL, works without a GPU) or libosmesa6 (OSMesa)"
)


def probe(name: str) -> str | None:
    """``None`` if MuJoCo can render offscreen with ``MUJOCO_GL=name``, else why not (one line).

    Tried in a subprocess, since MuJoCo fixes its backend when it is first imported.
    """
    code = (
        "import mujoco; m = mujoco.MjModel.from_xml_string('<mujoco/>'); "
        "r = mujoco.Renderer(m, 16, 16); r.render(); r.close()"
    )
    from agrosim.outputs.files import signals_held_off

    env = {**os.environ, "MUJOCO_GL": name}
    child: subprocess.Popen[str] | None = None
    try:
        with signals_held_off():  # a signal inside Popen would leave the child unknown
            child = subprocess.Popen(
                [sys.executable, "-c", code],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                text=True,
            )
        _, err = child.communicate(timeout=PROBE_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        child.kill()  # type: ignore[union-attr]
        child.wait()  # type: ignore[union-attr]
        return f"it did not answer within {PROBE_TIMEOUT_S:g} s"
    except BaseException:  # an interrupt: the probe must not outlive us
        if child is not None:
            child.kill()
            child.wait()
        raise
    if child.returncode == 0:
        return None
    lines = [line.strip() for line in err.splitlines() if line.strip()]
    useful = [x for x in lines if not x.startswith(("Traceback", "File ", "warnings.warn", "^"))]
    return (useful or lines or [f"exit code {child.returncode}"])[-1][:200]


def backend_works(name: str) -> bool:
    """Whether MuJoCo can open an offscreen context with ``MUJOCO_GL=name``."""
    return probe(name) is None


def choose_backend() -> str:
    """``MUJOCO_GL`` if set and working here, else the first of :data:`BACKENDS` that works.

    A ``MUJOCO_GL`` that is set is checked to be a backend agrosim renders with.

    Raises:
        AgrosimError: ``MUJOCO_GL`` names no offscreen backend or one that fails here, or no
            backend works, with what to install or set.
    """
    given = os.environ.get("MUJOCO_GL", "").strip()
    if given:
        if given.lower() not in GL_BACKEND.values:
            raise AgrosimError(
                f"MUJOCO_GL = {given!r} is not an OpenGL backend agrosim renders with; use one "
                f"of {', '.join(GL_BACKEND.values)}, or unset it to let agrosim choose"
            )
        why = probe(given.lower())
        if why is not None:
            display = (
                f" (DISPLAY is {os.environ['DISPLAY']!r})"
                if os.environ.get("DISPLAY")
                else " (no DISPLAY is set)"
            )
            need = display if given.lower() == "glfw" else ""
            raise AgrosimError(
                f"MUJOCO_GL = {given!r} cannot render here{need}: {why}; unset MUJOCO_GL to let "
                f"agrosim choose, or set {' or '.join(BACKENDS)}"
            )
        return given.lower()
    for name in BACKENDS:
        if backend_works(name):
            return name
    raise AgrosimError(f"no offscreen OpenGL backend works here: {INSTALL}, or set MUJOCO_GL")

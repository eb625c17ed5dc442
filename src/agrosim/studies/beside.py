"""A part of a study run in a second process, beside this one, on a machine's second core.

The study's Python work (building commands, the IK, the report's tables) runs on one core at a
time; a part that needs nothing from the rest (the reproduction's real-drive and input-shaping
parts) runs in a process of its own while the rest goes on, and its result comes back pickled.

The process is a fresh interpreter (``python -m agrosim.studies.beside``), not a fork: the
compiled kernels' OpenMP threads of this process are never copied half-way through their work,
and, unlike :mod:`multiprocessing`'s spawn, it never imports the caller's ``__main__`` again (a
script without an ``if __name__ == "__main__"`` guard works). The function and its arguments
go to it on its standard input, the result comes back on a pipe of its own; its standard
output and error are this process's, so that its warnings reach the user as they are.

Each process gets half the memory limit in force (:mod:`agrosim.scenario.budget`), so that the
two together stay within it; the step limit applies to each as it is. While both run, each
runs the compiled kernels on half the cores (:data:`THREADS_ENV` there, the kernel-thread limit
here), so that they do not fight over them. An error in the second
process is raised again here, with its own message; a signal that stops this process stops the
second one too: it is terminated on the way out, ignores the terminal's Ctrl-C itself so that
only this process reports it, and on Linux ends with this process even if this one is killed.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import pickle
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Any

from agrosim.errors import AgrosimError
from agrosim.scenario import budget

STOP_TIMEOUT_S = 5.0
"""How long the second process gets to end after SIGTERM before it is killed [s]."""
PR_SET_PDEATHSIG = 1
"""Linux's ``prctl`` option: a signal for this process when its parent dies."""
THREADS_ENV = "NUMBA_NUM_THREADS"
"""The environment variable that sets the second process's kernel threads."""


class Beside:
    """``fn(*args)`` started in a second process; :meth:`result` waits for it.

    ``fn`` is a module-level function, or its name ``"package.module:function"`` (imported in
    the second process only, so that it can start before this one has imported what ``fn``
    needs). Use as a context manager: leaving the block (normally, on an error or on a
    signal) ends the process.
    """

    def __init__(self, fn: Callable[..., Any] | str, *args: Any) -> None:
        limits = budget.current()
        threads = max(1, budget.available_cores() // 2)
        half = budget.Limits(max(1, limits.memory_bytes // 2), limits.adaptive_steps, threads)
        payload = pickle.dumps(sys.path) + pickle.dumps((fn, args, half))
        read, write = os.pipe()
        env = dict(os.environ)
        package_root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = os.pathsep.join(
            p for p in (package_root, env.get("PYTHONPATH", "")) if p
        )
        env[THREADS_ENV] = str(threads)
        try:
            self._process = subprocess.Popen(
                [sys.executable, "-m", "agrosim.studies.beside", str(write), str(os.getpid())],
                stdin=subprocess.PIPE,
                pass_fds=(write,),
                env=env,
            )
        finally:
            os.close(write)
        self._result = os.fdopen(read, "rb")
        self._done = False
        # while it runs, this process takes the other half of the memory limit and the cores
        self._threads: contextlib.AbstractContextManager[budget.Limits] | None = budget.limits(
            memory_bytes=half.memory_bytes, kernel_threads=threads
        )
        self._threads.__enter__()
        assert self._process.stdin is not None
        try:
            self._process.stdin.write(payload)
            self._process.stdin.close()
        except BrokenPipeError:  # it ended at once: result() says how
            pass

    def result(self) -> Any:
        """The value ``fn`` returned, once it has (its exception raised again)."""
        try:
            kind, value = pickle.load(self._result)
        except (EOFError, pickle.UnpicklingError):
            code = self._process.wait()
            raise AgrosimError(
                f"the study's second process ended without a result (exit code {code})"
            ) from None
        finally:
            self._done = True
        if kind == "error":
            raise value
        return value

    def close(self) -> None:
        """End the process (at once if it has not delivered its result)."""
        p = self._process
        if p.poll() is None and not self._done:
            p.terminate()
        if self._threads is not None:
            self._threads.__exit__(None, None, None)
            self._threads = None
        try:
            p.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
        self._result.close()

    def __enter__(self) -> Beside:
        return self

    def __exit__(
        self,
        _type: type[BaseException] | None,
        _exc: BaseException | None,
        _tb: TracebackType | None,
    ) -> None:
        self.close()


def _end_with_parent(parent: int) -> None:
    """Ask Linux to send SIGTERM here when the parent dies, even of SIGKILL (elsewhere: no-op).

    A parent that died before the request was made is seen by the changed parent id.
    """
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM))
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the pipe still ends us
            pass
    if os.getppid() != parent:
        os._exit(1)


def _serve(fd: int, parent: int) -> None:
    """The second process: read the call on stdin, run it, write the result to ``fd``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent reports Ctrl-C and stops us
    _end_with_parent(parent)
    out = os.fdopen(fd, "wb")
    try:
        sys.path[:] = pickle.load(sys.stdin.buffer)  # before the call's modules are imported
        fn, args, limits = pickle.load(sys.stdin.buffer)
        if isinstance(fn, str):
            module, _, name = fn.partition(":")
            fn = getattr(importlib.import_module(module), name)
        with budget.limits(limits.memory_bytes, limits.adaptive_steps, limits.kernel_threads):
            value: tuple[str, Any] = ("ok", fn(*args))
    except Exception as exc:  # sent back whole, raised again in the parent
        value = ("error", exc)
    try:
        data = pickle.dumps(value)
    except (pickle.PicklingError, TypeError, AttributeError):
        what = value[1]
        data = pickle.dumps(("error", AgrosimError(f"{type(what).__name__}: {what}")))
    try:
        out.write(data)
        out.close()
    except BrokenPipeError:  # the parent is gone
        pass


REPRODUCTION_PARTS = "agrosim.studies.reproduction:beside_parts"
"""The reproduction's parts that run beside the rest (input shaping, the real drive), by name:
the command line starts them before it imports the study (:func:`reproduction_parts`)."""


def reproduction_parts(model: str | Path | None, drive: object | None) -> Beside:
    """Start the reproduction's second process (``drive``: a two-inertia drive or ``None``)."""
    return Beside(REPRODUCTION_PARTS, model, drive)


if __name__ == "__main__":
    _serve(int(sys.argv[1]), int(sys.argv[2]))

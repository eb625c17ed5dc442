"""A part of a study run in a second process, beside this one, on a machine's second core.

The study's Python work (building commands, the IK, the report's tables) runs on one core at a
time; a part that needs nothing from the rest (the reproduction's real-drive and input-shaping
parts) runs in a process of its own while the rest goes on, and its result comes back pickled.

The process is a fresh interpreter, not a fork: the compiled kernels' OpenMP threads of this
process are never copied half-way through their work, and, unlike :mod:`multiprocessing`'s
spawn, it never imports the caller's ``__main__`` again (a script without an
``if __name__ == "__main__"`` guard works). It runs isolated (``python -I``) with this
process's ``sys.path``, so it imports exactly what this one would, whatever the working
directory or the environment holds. The function and its arguments go to it on its standard
input, the result comes back on a pipe of its own; its standard output and error are this
process's, so that its warnings reach the user as they are.

While both run, each may use half the memory limit in force (:mod:`agrosim.scenario.budget`'s
``memory_share``: a refusal says so and names the limit that would do) and runs the compiled
kernels on half the cores (never more than ``NUMBA_NUM_THREADS`` allows), so that together
they stay within the limit and do not fight over the cores; the step limit applies to each
as it is. An error in the second process is raised again here, whole (its class, message and
fields). The second process is in a session of its own, so the terminal's Ctrl-C reaches only
this process, which reports it and stops the second one; it also ends itself within
:data:`WATCH_PERIOD_S` when this process dies, even of SIGKILL.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import os
import pickle
import signal
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from types import TracebackType
from typing import Any

from agrosim.errors import AgrosimError
from agrosim.scenario import budget

TRACEBACK_ENV = "AGROSIM_TRACEBACK"
"""Set, the second process prints its own traceback of an error before sending it back."""
STOP_TIMEOUT_S = 5.0
"""How long the second process gets to end after SIGTERM before it is killed [s]."""
WATCH_PERIOD_S = 0.5
"""How often the second process checks that this one is still there [s]."""
THREADS_ENV = "NUMBA_NUM_THREADS"
"""The environment variable that sets the second process's kernel threads."""
_BOOT = (
    "import json, sys; sys.path[:] = json.loads(sys.argv[1]); "
    "from agrosim.studies.beside import _serve; _serve(int(sys.argv[2]), int(sys.argv[3]))"
)
"""The second process's first line: this process's ``sys.path``, then :func:`_serve`."""


def kernel_threads_each() -> int:
    """Kernel threads of each of the two processes: half the cores, at most numba's limit."""
    threads = max(1, budget.available_cores() // 2)
    text = os.environ.get(THREADS_ENV, "").strip()
    if text.isdigit() and int(text) >= 1:
        threads = min(threads, int(text))
    return threads


class Beside:
    """``fn(*args)`` started in a second process; :meth:`result` waits for it.

    ``fn`` is a module-level function, or its name ``"package.module:function"`` (imported in
    the second process only, so that it can start before this one has imported what ``fn``
    needs). Use as a context manager: leaving the block (normally, on an error or on a
    signal) ends the process.
    """

    def __init__(self, fn: Callable[..., Any] | str, *args: Any) -> None:
        threads = kernel_threads_each()
        limits = replace(budget.current(), kernel_threads=threads, memory_share=0.5)
        payload = pickle.dumps((fn, args, limits))
        read, write = os.pipe()
        env = {**os.environ, THREADS_ENV: str(threads)}
        argv = [sys.executable, "-I", "-c", _BOOT, json.dumps(sys.path), str(write)]
        try:
            self._process = subprocess.Popen(
                [*argv, str(os.getpid())],
                stdin=subprocess.PIPE,
                pass_fds=(write,),
                env=env,
                start_new_session=True,  # the terminal's Ctrl-C is this process's to report
            )
        finally:
            os.close(write)
        self._result = os.fdopen(read, "rb")
        self._done = False
        # while it runs, this process keeps the other half of the memory and the cores
        self._share: contextlib.AbstractContextManager[budget.Limits] | None = budget.limits(
            kernel_threads=threads, memory_share=0.5
        )
        self._share.__enter__()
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
            self._release()  # it is done: this process may use the whole limit again
        if kind == "error":
            raise value
        return value

    def _release(self) -> None:
        if self._share is not None:
            self._share.__exit__(None, None, None)
            self._share = None

    def close(self) -> None:
        """End the process (at once if it has not delivered its result)."""
        p = self._process
        if p.poll() is None and not self._done:
            p.terminate()
        self._release()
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


def _watch_parent(parent: int) -> None:
    """End this process (SIGTERM to itself) once ``parent`` is no longer its parent."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(WATCH_PERIOD_S)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, name="agrosim-watch-parent", daemon=True).start()


def _serve(fd: int, parent: int) -> None:
    """The second process: read the call on stdin, run it, write the result to ``fd``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent reports Ctrl-C and stops us
    _watch_parent(parent)
    out = os.fdopen(fd, "wb")
    try:
        fn, args, limits = pickle.load(sys.stdin.buffer)
        if isinstance(fn, str):
            module, _, name = fn.partition(":")
            fn = getattr(importlib.import_module(module), name)
        with budget.limits(
            limits.memory_bytes,
            limits.adaptive_steps,
            limits.kernel_threads,
            limits.memory_share,
        ):
            value: tuple[str, Any] = ("ok", fn(*args))
    except Exception as exc:  # sent back whole, raised again in the parent
        if os.environ.get(TRACEBACK_ENV):
            traceback.print_exc()
        value = ("error", exc)
    try:
        data = pickle.dumps(value)
        if value[0] == "error":
            pickle.loads(data)  # an exception that cannot be rebuilt goes as its text
    except Exception:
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

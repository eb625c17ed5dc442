"""Output folders: one run each, written all or nothing, locked against a concurrent run.

What a folder ``--out DIR`` holds:

* after a run: exactly that run's files, listed in ``DIR/.agrosim-run.json`` (the manifest:
  files, command, agrosim version, time);
* after a rerun: the new run's files only. The earlier run's files (those its manifest lists)
  are replaced as a whole, in one step, once the new run has finished;
* after a failed or interrupted run: what it held before, untouched (an earlier run stays; a
  folder the run created is removed again).

A folder that holds anything else (files no manifest lists) is refused before any work, unless
``force``: then the run is written beside those files, which agrosim never deletes (a file of the
same name as one of the run's is not replaced either: the run fails with DIR as it was). Files
are staged in a hidden folder inside DIR itself, so only DIR must be writable (its parent may be
read-only: a mount point, ``--out .``), and moved into place by renames while signals are held
off. A lock file ``DIR/.agrosim-lock`` keeps a second run out of DIR while one is writing it; it
is removed when the run ends. Entries named ``.agrosim-*`` are agrosim's own; staging left
behind by a killed run is removed by the next run.
"""

from __future__ import annotations

import contextlib
import csv
import datetime
import errno
import fcntl
import json
import os
import shutil
import signal
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from agrosim import __version__
from agrosim.errors import AgrosimError

if TYPE_CHECKING:
    from agrosim.engines.base import SimulationResult

OWN_PREFIX = ".agrosim-"
"""Entries of an output folder that belong to agrosim itself."""
MANIFEST = ".agrosim-run.json"
"""The manifest of the run a folder holds."""
LOCK = ".agrosim-lock"
"""The lock file of a folder being written."""
STAGING = ".agrosim-staging-"
REPLACED = ".agrosim-replaced-"
LISTED = 5
"""Foreign entries named in a refusal."""


class OutputError(AgrosimError):
    """An output folder cannot be used (a file, not writable, foreign files, in use, disk full)."""


# --- Signals held off while files are moved into place -------------------------------------------

_held = 0
_pending: list[int] = []


def signals_held() -> bool:
    """Whether a commit is moving files into place (a signal handler must then wait)."""
    return _held > 0


def hold_signal(signum: int) -> None:
    """Remember ``signum`` for when the commit in progress has finished."""
    _pending.append(signum)


@contextlib.contextmanager
def signals_held_off() -> Iterator[None]:
    """Hold SIGINT, SIGTERM and SIGHUP (through the command line's handler) until the block ends.

    For steps that must not be cut in half: moving files into place, starting a child process
    (a signal inside ``Popen`` would leave the child running, unknown to anyone).
    """
    global _held
    _held += 1
    try:
        yield
    finally:
        _held -= 1
        if not _held and _pending:
            signum = _pending.pop(0)
            _pending.clear()
            signal.raise_signal(signum)  # the handler runs now, after the commit


# --- Folders -------------------------------------------------------------------------------------

_open: dict[Path, OutputFolder] = {}
"""Folders this process holds, by resolved path."""
_staged: set[Path] = set()
"""Staging and replaced-file folders in use (removed by :func:`emergency_cleanup`)."""


def _manifest_files(out: Path) -> list[str] | None:
    try:
        data = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
        files = data["files"]
        if isinstance(files, list) and all(isinstance(f, str) for f in files):
            return [f for f in files if f and "/" not in f and f not in (".", "..")]
    except (OSError, ValueError, KeyError, TypeError):
        pass
    return None


def foreign_entries(out: Path) -> list[str]:
    """Entries of ``out`` that are neither agrosim's own nor listed in its manifest, sorted."""
    listed = set(_manifest_files(out) or [])
    return sorted(
        e.name for e in out.iterdir() if not e.name.startswith(OWN_PREFIX) and e.name not in listed
    )


def check_output_dir(out: str | Path, force: bool = False) -> Path:
    """Fail early, before any work, if ``out`` cannot become this run's output folder.

    Raises:
        OutputError: ``out`` is empty, a file, not writable, or holds files of something else
            (unless ``force``), one line naming it.
    """
    if str(out).strip() == "":
        raise OutputError("the output folder '' is empty; give a folder (new or existing)")
    out = Path(out)
    try:
        if out.is_symlink() and not out.exists():
            out.resolve(strict=True)  # a loop raises RuntimeError (OSError ELOOP on 3.13)
            raise OutputError(
                f"output folder {str(out)!r} is a symbolic link to nothing; give a folder "
                "(new or existing)"
            )
        if out.exists() and not out.is_dir():
            raise OutputError(
                f"output path {str(out)!r} is a file; give a folder (new or existing)"
            )
        probe = out if out.is_dir() else out.resolve().parent
    except FileNotFoundError:  # the link's target is missing
        raise OutputError(
            f"output folder {str(out)!r} is a symbolic link to nothing; give a folder "
            "(new or existing)"
        ) from None
    except (RuntimeError, OSError) as exc:  # a loop of symbolic links, a name too long
        loop = isinstance(exc, RuntimeError) or getattr(exc, "errno", None) == errno.ELOOP
        why = "a loop of symbolic links" if loop else getattr(exc, "strerror", None) or str(exc)
        raise OutputError(
            f"output folder {str(out)!r} cannot be used ({why}); give a folder (new or existing)"
        ) from None
    while not probe.exists():
        probe = probe.parent
    try:  # the only reliable test (root ignores permission bits; some file systems refuse all)
        Path(tempfile.mkdtemp(prefix=f"{OWN_PREFIX}probe-", dir=probe)).rmdir()
    except OSError as exc:
        raise OutputError(
            f"output folder {str(out)!r} cannot be written ({exc.strerror} in {str(probe)!r}); "
            "choose a writable place"
        ) from None
    if out.is_dir() and not force:
        foreign = foreign_entries(out)
        if foreign:
            shown = ", ".join(foreign[:LISTED]) + (", …" if len(foreign) > LISTED else "")
            n = len(foreign)
            raise OutputError(
                f"output folder {str(out)!r} holds {n} entr{'ies' if n != 1 else 'y'} that no "
                f"agrosim run wrote ({shown}); give a new or empty folder, or --force to write "
                "beside them (they are kept)"
            )
    return out


class OutputFolder:
    """A folder held by this process for one run: locked, and removed again if it stays empty."""

    def __init__(self, out: Path, command: str | None) -> None:
        self.path = out
        self.command = command
        self._created: list[Path] = []
        self._lock_fd: int | None = None
        self.committed = False

    def _acquire(self) -> None:
        missing = []
        p = self.path.absolute()
        while not p.exists():
            missing.append(p)
            p = p.parent
        self.path.mkdir(parents=True, exist_ok=True)
        self._created = [d for d in missing if d.is_dir()]  # deepest first
        lock = self.path / LOCK
        for _ in range(100):
            fd = os.open(lock, os.O_CREAT | os.O_RDWR, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.read(fd, 32).decode(errors="replace").strip() or "?"
                os.close(fd)
                self._remove_created()
                raise OutputError(
                    f"output folder {str(self.path)!r} is being written by another agrosim run "
                    f"(pid {holder}); wait for it to finish, or choose another folder"
                ) from None
            try:
                same = os.fstat(fd).st_ino == os.stat(lock).st_ino
            except FileNotFoundError:
                same = False
            if same:  # not a lock file its last holder removed while we waited for it
                break
            os.close(fd)
        else:  # pragma: no cover - a hundred lock files removed under us
            raise OutputError(f"cannot lock output folder {str(self.path)!r}")
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._lock_fd = fd
        for e in self.path.iterdir():  # left by a run that was killed (we hold the lock now)
            if e.name.startswith((STAGING, REPLACED)):
                shutil.rmtree(e, ignore_errors=True)

    def _remove_created(self) -> None:
        for d in self._created:
            with contextlib.suppress(OSError):
                d.rmdir()  # only if empty

    def _release(self) -> None:
        if self._lock_fd is not None:
            with contextlib.suppress(OSError):
                (self.path / LOCK).unlink()
            os.close(self._lock_fd)
            self._lock_fd = None
        if not self.committed:
            self._remove_created()

    @contextlib.contextmanager
    def staged(self) -> Iterator[Path]:
        """A fresh hidden folder inside this one; its files replace the folder's run on success."""
        tmp: Path | None = None
        try:
            with signals_held_off():  # no signal between creating it and knowing it
                tmp = Path(tempfile.mkdtemp(prefix=f"{STAGING}{os.getpid()}-", dir=self.path))
                _staged.add(tmp)
            try:
                yield tmp
            except OSError as exc:  # a write failed (disk full, quota, file too large)
                raise _write_error(self.path, exc) from None
            self._commit(tmp)
        finally:
            if tmp is not None:
                shutil.rmtree(tmp, ignore_errors=True)
                _staged.discard(tmp)

    def _commit(self, tmp: Path) -> None:
        new = sorted(tmp.iterdir())
        names = [item.name for item in new]
        old = _manifest_files(self.path) or []
        theirs = [
            n
            for n in names
            if n not in old and ((self.path / n).exists() or (self.path / n).is_symlink())
        ]
        if theirs:  # --force writes beside what is not agrosim's, never over it
            raise OutputError(
                f"output folder {str(self.path)!r} holds {', '.join(theirs)}, which no agrosim "
                "run wrote, where this run would write its own; nothing was written: move "
                f"{'it' if len(theirs) == 1 else 'them'} or choose another folder"
            )
        with signals_held_off():
            trash = Path(tempfile.mkdtemp(prefix=f"{REPLACED}{os.getpid()}-", dir=self.path))
            _staged.add(trash)
            moved: list[str] = []
            placed: list[str] = []
            try:
                for name in dict.fromkeys([*old, *names]):
                    if (self.path / name).exists() or (self.path / name).is_symlink():
                        os.replace(self.path / name, trash / name)
                        moved.append(name)
                for item in new:
                    os.replace(item, self.path / item.name)
                    placed.append(item.name)
                manifest = {
                    "agrosim": __version__,
                    "command": self.command,
                    "written": datetime.datetime.now(datetime.timezone.utc).isoformat(
                        timespec="seconds"
                    ),
                    "files": names,
                }
                part = trash / MANIFEST
                part.write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
                os.replace(part, self.path / MANIFEST)
            except OSError as exc:  # put the earlier run back as it was
                for name in placed:
                    with contextlib.suppress(OSError):
                        os.replace(self.path / name, tmp / name)
                for name in moved:
                    with contextlib.suppress(OSError):
                        os.replace(trash / name, self.path / name)
                raise _write_error(self.path, exc) from None
            finally:
                self.committed = self.committed or len(placed) == len(new)
        shutil.rmtree(trash, ignore_errors=True)
        _staged.discard(trash)


def _write_error(out: Path, exc: OSError) -> OutputError:
    reason = exc.strerror or (errno.errorcode.get(exc.errno or 0) if exc.errno else None) or exc
    name = f" ({Path(exc.filename).name})" if exc.filename else ""
    return OutputError(
        f"writing into {str(out)!r} failed{name}: {reason}; the folder holds what it held "
        "before this run"
    )


@contextlib.contextmanager
def output_folder(
    out: str | Path, force: bool = False, command: str | None = None
) -> Iterator[OutputFolder]:
    """Hold ``out`` for one run: checked, created if needed, locked; released at the end.

    Raises:
        OutputError: as :func:`check_output_dir`, or another run holds the folder.
    """
    path = check_output_dir(out, force)
    folder = OutputFolder(path, command)
    key = path.resolve()
    try:
        with signals_held_off():  # created and locked, or neither, whatever arrives meanwhile
            folder._acquire()
            _open[key] = folder
        yield folder
    finally:
        _open.pop(key, None)
        folder._release()


@contextlib.contextmanager
def staged_output(out: str | Path) -> Iterator[Path]:
    """Yield a temporary folder; on success its files become the run ``out`` holds.

    On an error or an interrupt it is deleted and ``out`` stays as it was. ``out`` is held for
    the run if this process does not hold it yet (:func:`output_folder`).
    """
    folder = _open.get(Path(out).resolve()) if str(out).strip() else None
    with contextlib.ExitStack() as stack:
        if folder is None:
            folder = stack.enter_context(output_folder(out))
        with folder.staged() as tmp:
            yield tmp


def emergency_cleanup() -> None:
    """Remove every staging folder and lock of this process at once (a second interrupt)."""
    for tmp in list(_staged):
        shutil.rmtree(tmp, ignore_errors=True)
    for folder in list(_open.values()):
        folder._release()


# --- Files ---------------------------------------------------------------------------------------


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write ``data`` as indented JSON."""
    path.write_text(json.dumps(data, indent=2) + "\n")


TIMESERIES_COLUMNS = (
    ["t_s"]
    + [f"p_cmd_{a}_m" for a in "xyz"]
    + [f"p_{a}_m" for a in "xyz"]
    + [f"dp_{a}_m" for a in "xyz"]
    + [f"theta_cmd{i}_rad" for i in (1, 2, 3)]
    + [f"theta{i}_rad" for i in (1, 2, 3)]
)
"""Columns of ``timeseries.csv``: time; commanded and realised P; Δp; commanded and realised
joint angles."""


DRIVE_TIMESERIES_COLUMNS = [f"motor{i}_rad" for i in (1, 2, 3)] + [
    f"tau_m{i}_nm" for i in (1, 2, 3)
]
"""Columns added with a two-inertia drive: motor angles (link side) and motor torques."""


def write_timeseries(path: Path, r: SimulationResult) -> None:
    """Write a run's time series as CSV with :data:`TIMESERIES_COLUMNS` (and the drive's).

    Row by row, so that writing needs little memory beyond the result's own.
    """
    import numpy as np

    columns = [r.t, r.p_cmd, r.p, r.error, r.q_cmd, r.q]
    header = list(TIMESERIES_COLUMNS)
    if r.drive is not None:
        columns += [r.drive.theta, r.drive.tau_m]
        header += DRIVE_TIMESERIES_COLUMNS
    table = np.column_stack(columns)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows([repr(float(x)) for x in row] for row in table)


def write_run(out: str | Path, r: SimulationResult) -> Path:
    """Write ``timeseries.csv``, ``summary.json`` and ``errors.png`` of one run into ``out``."""
    from agrosim.outputs.plots import plot_errors

    with staged_output(out) as tmp:
        write_timeseries(tmp / "timeseries.csv", r)
        write_json(tmp / "summary.json", r.summary())
        plot_errors(r, tmp / "errors.png")
    return Path(out)


def write_results(path: Path, rows: list[dict[str, Any]]) -> None:
    """Write a sweep's rows as CSV with :data:`agrosim.studies.sweep.COLUMNS`."""
    from agrosim.studies.sweep import COLUMNS, DRIVE_COLUMNS

    columns = COLUMNS + (DRIVE_COLUMNS if any(DRIVE_COLUMNS[0] in r for r in rows) else [])
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})


MODES_FILES = ("modes.json", "workspace_map.png")
"""What ``agrosim modes --out`` writes."""


def write_modes(
    out: str | Path,
    data: dict[str, Any],
    wmap: Any,
    trace_rz: Any = None,
) -> Path:
    """Write ``modes.json`` (``data`` and the map's numbers) and ``workspace_map.png`` into ``out``.

    Args:
        out: The folder.
        data: The modes, JSON-ready.
        wmap: The workspace map (:class:`agrosim.studies.modal_map.WorkspaceMap`).
        trace_rz: Optional (n, 2) (reach, height) trace to draw on the map [m].
    """
    from agrosim.outputs.plots import plot_workspace_map
    from agrosim.studies.modal_map import map_summary

    with staged_output(out) as tmp:
        write_json(tmp / MODES_FILES[0], {**data, "workspace_map": map_summary(wmap)})
        plot_workspace_map(wmap, tmp / MODES_FILES[1], trace_rz)
    return Path(out)

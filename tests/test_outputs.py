"""Output folders through the command line: one run each, replaced as a whole, kept on failure,
locked against a concurrent run, and usable when only the folder itself is writable."""

from __future__ import annotations

import contextlib
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from clirun import assert_one_line_error, env, run

QUICK = ("simulate", "--variant", "III", "--tail", "0.05")
SWEEP = ("sweep", "--vmax", "1", "2", "--amax-ratio", "5", "--tail", "0.05", "--quiet")


def files(out: Path) -> list[str]:
    return sorted(p.name for p in out.iterdir())


def manifest(out: Path) -> dict:
    return json.loads((out / ".agrosim-run.json").read_text())


def snapshot(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(out.iterdir())}


def test_a_rerun_replaces_the_earlier_run_as_a_whole(tmp_path):
    out = tmp_path / "o"
    assert run(*SWEEP, "--payload", "0", "1", "--out", str(out)).returncode == 0
    assert "heatmap.png" in files(out)  # two swept parameters
    r = run(*SWEEP, "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert files(out) == [".agrosim-run.json", "errors_vs_speed.png", "results.csv"]
    assert manifest(out)["files"] == ["errors_vs_speed.png", "results.csv"]
    assert "--payload" not in manifest(out)["command"]
    r = run(*QUICK, "--out", str(out))  # another command's run replaces it too
    assert r.returncode == 0, r.stderr
    assert files(out) == [".agrosim-run.json", "errors.png", "summary.json", "timeseries.csv"]


def test_a_failed_rerun_keeps_the_earlier_run(tmp_path):
    out = tmp_path / "o"
    assert run(*QUICK, "--out", str(out)).returncode == 0
    before = snapshot(out)
    r = run(*QUICK, "--end", "0", "0", "1", "--out", str(out))
    assert_one_line_error(r, "base axis")
    assert snapshot(out) == before


def test_a_failed_write_names_the_folder_and_keeps_the_earlier_run(tmp_path):
    out = tmp_path / "o"
    assert run(*QUICK, "--out", str(out)).returncode == 0
    before = snapshot(out)

    def small_files() -> None:  # as a full disk would: writes beyond 100 kB fail
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, 100_000))

    r = run("simulate", "--variant", "III", "--out", str(out), preexec=small_files)
    line = assert_one_line_error(r, f"writing into {str(out)!r} failed: File too large")
    assert "the folder holds what it held before" in line and "None" not in line
    assert snapshot(out) == before


def test_a_folder_of_something_else_needs_force_and_its_files_are_kept(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    r = run(*QUICK, "--out", str(out))
    assert_one_line_error(r, "holds 1 entry that no agrosim run wrote (notes.txt)")
    assert files(out) == ["notes.txt"]
    assert run(*QUICK, "--out", str(out), "--force").returncode == 0
    assert (out / "notes.txt").read_text() == "mine"
    assert "notes.txt" not in manifest(out)["files"]
    assert run(*QUICK, "--out", str(out)).returncode == 2  # still holds something else
    assert run(*QUICK, "--out", str(out), "--force").returncode == 0  # the run is replaced
    assert (out / "notes.txt").read_text() == "mine"
    assert files(out) == [
        ".agrosim-run.json",
        "errors.png",
        "notes.txt",
        "summary.json",
        "timeseries.csv",
    ]


def test_leftovers_of_a_killed_run_are_removed_by_the_next_one(tmp_path):
    out = tmp_path / "o"
    (out / ".agrosim-staging-999999-x").mkdir(parents=True)
    (out / ".agrosim-staging-999999-x" / "half.csv").write_text("t_s,")
    (out / ".agrosim-lock").write_text("999999\n")  # a lock file nobody holds
    r = run(*QUICK, "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert files(out) == [".agrosim-run.json", "errors.png", "summary.json", "timeseries.csv"]


def test_a_concurrent_run_into_the_same_folder_is_refused_at_once(tmp_path):
    out = tmp_path / "o"
    first = subprocess.Popen(
        [sys.executable, "-m", "agrosim", "simulate", "--variant", "I", "--tail", "60",
         "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env(),
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while not (out / ".agrosim-lock").exists():
            assert time.monotonic() < deadline and first.poll() is None, first.stderr
            time.sleep(0.01)
        second = run(*QUICK, "--out", str(out))
        assert_one_line_error(second, f"is being written by another agrosim run (pid {first.pid})")
        _, err = first.communicate(timeout=300)
        assert first.returncode == 0, err
    finally:
        first.kill()
    assert files(out) == [".agrosim-run.json", "errors.png", "summary.json", "timeseries.csv"]
    assert manifest(out)["command"].endswith("--tail 60 --out " + str(out))


@contextlib.contextmanager
def _read_only_parent(tmp_path: Path) -> Iterator[tuple[Path, Path]]:
    """(parent, out): out writable, parent read-only.

    By permissions, or (as root, whom permissions do not stop) as a read-only mount with out a
    writable mount point inside it.
    """
    parent, out = tmp_path / "mount", tmp_path / "mount" / "out"
    out.mkdir(parents=True)
    if os.geteuid() != 0:
        parent.chmod(0o555)
        try:
            yield parent, out
        finally:
            parent.chmod(0o755)
        return
    writable = tmp_path / "disk"
    writable.mkdir()
    mounted: list[Path] = []
    try:
        for cmd, target in (
            (["mount", "--bind", str(parent), str(parent)], parent),
            (["mount", "-o", "remount,bind,ro", str(parent)], None),
            (["mount", "--bind", str(writable), str(out)], out),
        ):
            if subprocess.run(cmd, capture_output=True, check=False).returncode != 0:
                pytest.skip("needs permission to mount (or to run as a user without root)")
            if target is not None:
                mounted.append(target)
        yield parent, out
    finally:
        for target in reversed(mounted):
            subprocess.run(["umount", str(target)], capture_output=True, check=False)


def test_an_existing_folder_whose_parent_is_read_only_works(tmp_path):
    with _read_only_parent(tmp_path) as (parent, out):
        with pytest.raises(OSError):
            (parent / "probe").mkdir()  # really read-only
        r = run(*QUICK, "--out", str(out))
        assert r.returncode == 0, r.stderr
        assert files(out) == [".agrosim-run.json", "errors.png", "summary.json", "timeseries.csv"]
        again = run(*SWEEP, "--out", ".", cwd=out)  # --out .
        assert again.returncode == 0, again.stderr
        assert files(out) == [".agrosim-run.json", "errors_vs_speed.png", "results.csv"]
        assert sorted(p.name for p in parent.iterdir()) == ["out"]  # nothing beside it
        refused = run(*QUICK, "--out", str(parent / "new"))
        assert_one_line_error(refused, "cannot be written")


def test_the_library_writes_with_the_same_rules(tmp_path):
    from agrosim import engines
    from agrosim.outputs.files import write_run
    from agrosim.scenario import variant

    r = engines.get("mujoco").simulate(variant("III", tail_s=0.05))
    write_run(tmp_path / "o", r)
    write_run(tmp_path / "o", r)
    assert files(tmp_path / "o") == [
        ".agrosim-run.json",
        "errors.png",
        "summary.json",
        "timeseries.csv",
    ]
    assert manifest(tmp_path / "o")["command"] is None


@pytest.mark.skipif(shutil.which("true") is None, reason="needs a shell")
def test_no_lock_or_staging_is_left_after_any_run(tmp_path):
    out = tmp_path / "o"
    assert run(*QUICK, "--out", str(out)).returncode == 0
    assert run(*QUICK, "--stiffness", "0", "--out", str(out)).returncode == 2
    assert not [
        p for p in out.iterdir() if p.name.startswith(".agrosim-") and p.name != ".agrosim-run.json"
    ]

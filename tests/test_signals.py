"""SIGINT and SIGTERM, sent to real command-line processes at work: each stops at once with one
line and 128 + the signal, leaves no staging, no child process, and the output folder as it was.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from clirun import env

EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143}


def start(*args: str, **extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "agrosim", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env(**extra),
    )


def wait_for(p: subprocess.Popen[str], condition: Callable[[], bool], timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if p.poll() is not None:
            raise AssertionError(f"finished before the signal: {p.communicate()}")
        assert time.monotonic() < deadline, "the command never reached the phase to interrupt"
        time.sleep(0.002)


def children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def interrupt(p: subprocess.Popen[str], sig: int) -> tuple[str, float]:
    """Send ``sig``; the stderr and how long the process took to end after it [s]."""
    t = time.monotonic()
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    return err, time.monotonic() - t


def assert_stopped(p: subprocess.Popen[str], sig: int, err: str) -> None:
    assert p.returncode == EXIT[sig], (p.returncode, err)
    lines = err.strip().splitlines()
    assert lines[-1].startswith(f"agrosim: interrupted by {signal.Signals(sig).name}"), err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err


def staged(out: Path) -> list[str]:
    return [e.name for e in out.iterdir() if e.name.startswith(".agrosim-")] if out.exists() else []


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_while_writing_removes_what_was_staged(tmp_path, sig):
    out = tmp_path / "o"
    p = start("simulate", "--variant", "I", "--tail", "120", "--out", str(out))
    wait_for(p, lambda: any(n.startswith(".agrosim-staging-") for n in staged(out)))
    err, _ = interrupt(p, sig)
    assert_stopped(p, sig, err)
    assert err.strip().endswith("; nothing was written"), err
    assert not out.exists()  # the folder this run created is gone with what it staged


def test_a_signal_during_a_rerun_keeps_the_earlier_run(tmp_path):
    out = tmp_path / "o"
    first = subprocess.run(
        [sys.executable, "-m", "agrosim", "simulate", "--variant", "III", "--tail", "0.05",
         "--out", str(out)], capture_output=True, env=env(), check=True,
    )  # fmt: skip
    assert first.returncode == 0
    before = {e.name: e.read_bytes() for e in out.iterdir()}
    p = start("simulate", "--variant", "I", "--tail", "120", "--out", str(out))
    wait_for(p, lambda: any(n.startswith(".agrosim-staging-") for n in staged(out)))
    err, _ = interrupt(p, signal.SIGTERM)
    assert_stopped(p, signal.SIGTERM, err)
    assert err.strip().endswith(f"; {str(out)!r} holds what it held before"), err
    assert {e.name: e.read_bytes() for e in out.iterdir()} == before


def test_a_signal_during_a_long_rollout_stops_it_at_once(tmp_path):
    out = tmp_path / "o"
    p = start("simulate", "--variant", "I", "--tail", "400", "--out", str(out))
    wait_for(p, lambda: (out / ".agrosim-lock").exists())
    time.sleep(3.0)  # planning and the IK grid done: MuJoCo's rollout (~1.6 M steps) is running
    err, took = interrupt(p, signal.SIGTERM)
    assert_stopped(p, signal.SIGTERM, err)
    assert took < 3.0, took  # not held off until the compiled call returns
    assert not out.exists()


def test_run_interruptible_returns_at_once_from_a_long_compiled_call():
    code = """
import math, signal, sys, threading, time
import numba
from agrosim.engines.base import run_interruptible, worker_running

@numba.njit(nogil=True, cache=False)
def spin(n):
    x = 0.0
    for i in range(n):
        x = math.sin(x + i)  # nothing the compiler can fold away
    return x

spin(10)
threading.Timer(0.5, lambda: signal.raise_signal(signal.SIGINT)).start()
t = time.monotonic()
try:
    run_interruptible(lambda: spin(10**11))
except KeyboardInterrupt:
    print(f"interrupted after {time.monotonic() - t:.2f} s, worker running: {worker_running()}")
    sys.stdout.flush()
    import os; os._exit(0)
"""
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env(), timeout=120
    )
    assert r.returncode == 0, r.stderr
    took = float(r.stdout.split("after ")[1].split()[0])
    assert took < 1.5 and "worker running: True" in r.stdout, r.stdout


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_sweep_stops_between_and_within_chunks(tmp_path, sig):
    out = tmp_path / "o"
    p = start("sweep", "--vmax", *[str(0.5 + 0.1 * i) for i in range(30)], "--amax-ratio", "5",
              "--tail", "3", "--chunk-size", "2", "--out", str(out))  # fmt: skip
    wait_for(p, lambda: (out / ".agrosim-lock").exists())
    time.sleep(2.5)
    err, took = interrupt(p, sig)
    assert_stopped(p, sig, err)
    assert took < 5 and not out.exists()


def test_reproduce_and_validate_stop_cleanly(tmp_path):
    # validate runs about 1.5 s in all: it is interrupted soon after it holds its folder
    for command, sig, after in (
        ("reproduce", signal.SIGINT, 2.0),
        ("validate", signal.SIGTERM, 0.2),
    ):
        out = tmp_path / command
        p = start(command, "--out", str(out), *(["--quiet"] if command == "reproduce" else []))
        wait_for(p, lambda out=out: (out / ".agrosim-lock").exists())
        time.sleep(after)
        err, took = interrupt(p, sig)
        assert_stopped(p, sig, err)
        assert took < 5 and not out.exists(), (command, took)


def test_render_stops_its_gl_probe_and_its_encoder(tmp_path):
    # The GL probe: a child python that imports MuJoCo and renders 16 × 16 pixels.
    out = tmp_path / "r"
    p = start("render", "--variant", "III", "--width", "160", "--height", "90", "--out", str(out))
    wait_for(p, lambda: bool(children(p.pid)))
    probe = children(p.pid)
    err, _ = interrupt(p, signal.SIGTERM)
    assert_stopped(p, signal.SIGTERM, err)
    time.sleep(0.5)
    assert not any(alive(c) for c in probe), probe
    assert not out.exists()
    # ffmpeg, once frames are being encoded (MUJOCO_GL set: no probe).
    p = start("render", "--variant", "I", "--tail", "5", "--width", "160", "--height", "90",
              "--out", str(out), MUJOCO_GL="egl")  # fmt: skip
    wait_for(p, lambda: any(n.startswith(".agrosim-staging-") for n in staged(out)))
    wait_for(p, lambda: bool(children(p.pid)))
    encoder = children(p.pid)
    err, _ = interrupt(p, signal.SIGINT)
    assert_stopped(p, signal.SIGINT, err)
    time.sleep(0.5)
    assert not any(alive(c) for c in encoder), encoder
    assert not out.exists()


def test_an_interrupted_dask_sweep_cancels_its_tasks(tmp_path):
    from dask.distributed import Client, LocalCluster

    out = tmp_path / "o"
    with (
        LocalCluster(
            n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        p = start("sweep", "--vmax", *[str(0.5 + 0.05 * i) for i in range(40)], "--amax-ratio",
                  "5", "--tail", "2", "--chunk-size", "1", "--scheduler",
                  cluster.scheduler_address, "--out", str(out), "--quiet")  # fmt: skip
        wait_for(p, lambda: bool(client.processing()[next(iter(client.processing()))]))
        err, _ = interrupt(p, signal.SIGTERM)
        assert_stopped(p, signal.SIGTERM, err)
        deadline = time.monotonic() + 30
        while any(client.processing().values()) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(client.processing().values()), client.processing()
    assert not out.exists()


@pytest.mark.skipif(not hasattr(os, "killpg"), reason="POSIX process groups")
def test_ctrl_c_to_the_whole_group_is_one_line_too(tmp_path):
    out = tmp_path / "o"
    p = subprocess.Popen(
        [sys.executable, "-m", "agrosim", "sweep", "--vmax", "1", "2", "3", "--amax-ratio", "5",
         "--tail", "20", "--chunk-size", "1", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env(),
        start_new_session=True,
    )  # fmt: skip
    wait_for(p, lambda: (out / ".agrosim-lock").exists())
    time.sleep(1.5)
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert_stopped(p, signal.SIGINT, err)
    assert not out.exists()


@pytest.mark.parametrize(
    ("sig", "after"), [(signal.SIGTERM, 1.0), (signal.SIGINT, 1.0), (signal.SIGINT, 0.02)]
)
def test_reproduce_stops_its_second_process(tmp_path, sig, after):
    # 0.02 s: while the second process is still starting its interpreter
    out = tmp_path / "o"
    p = subprocess.Popen(
        [sys.executable, "-m", "agrosim", "reproduce", "--quiet", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env(),
        start_new_session=True,
    )  # fmt: skip
    wait_for(p, lambda: bool(beside(p.pid)))
    second = beside(p.pid)
    time.sleep(after)
    if sig == signal.SIGINT:  # Ctrl-C in a terminal: the whole group gets it
        os.killpg(p.pid, sig)
        _, err = p.communicate(timeout=60)
    else:
        err, _ = interrupt(p, sig)
    assert_stopped(p, sig, err)
    assert len(err.strip().splitlines()) == 1, err  # the second process says nothing
    time.sleep(0.5)
    assert not any(alive(c) for c in second), second
    assert not out.exists()


def beside(pid: int) -> list[int]:
    """The second process of a reproduce (not MuJoCo's import-time GLFW probe, say)."""
    out = []
    for c in children(pid):
        try:
            cmd = Path(f"/proc/{c}/cmdline").read_bytes()
        except OSError:
            continue
        if b"agrosim.studies.beside" in cmd:
            out.append(c)
    return out

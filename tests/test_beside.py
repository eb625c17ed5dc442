"""The second process of a study (:mod:`agrosim.studies.beside`): results, errors, limits, ends."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time

import pytest

from agrosim.errors import LimitError, ScenarioError
from agrosim.scenario import budget
from agrosim.studies.beside import Beside
from clirun import env


def test_the_result_comes_back():
    with Beside(math.factorial, 25) as b:
        assert b.result() == math.factorial(25)


def test_an_error_is_raised_again_with_its_message():
    with Beside(budget.parse_size, "lots") as b, pytest.raises(ScenarioError, match="'lots'"):
        b.result()


def test_it_gets_half_the_memory_limit_and_the_same_step_limit():
    with budget.limits(memory_bytes=1000, adaptive_steps=77), Beside(budget.current) as b:
        threads = max(1, budget.available_cores() // 2)
        assert b.result() == budget.Limits(1000, 77, threads, 0.5)


def test_a_limit_error_comes_back_whole_and_names_the_limit_that_would_do():
    with budget.limits(memory_bytes=1000), Beside(budget.check_memory, 800, "a run") as b:
        with pytest.raises(LimitError) as err:
            b.result()
    assert err.value.setting == "memory" and err.value.value == 1600
    assert "above 50% of the limit of 1000 B (the study runs in two processes" in str(err.value)


def test_its_kernel_threads_respect_numba_num_threads(monkeypatch):
    from agrosim.studies.beside import kernel_threads_each

    monkeypatch.setattr(budget, "available_cores", lambda: 4)
    monkeypatch.setenv("NUMBA_NUM_THREADS", "1")
    assert kernel_threads_each() == 1
    monkeypatch.setenv("NUMBA_NUM_THREADS", "8")
    assert kernel_threads_each() == 2


def test_its_kernels_use_half_the_cores():
    with Beside(os.getenv, "NUMBA_NUM_THREADS") as b:
        assert b.result() == str(max(1, budget.available_cores() // 2))


def test_leaving_the_block_ends_a_process_still_at_work():
    t = time.monotonic()
    with Beside(time.sleep, 600) as b:
        pid = b._process.pid
    assert time.monotonic() - t < 10
    assert b._process.returncode is not None, pid


def test_a_script_without_a_main_guard_can_use_it(tmp_path):
    script = tmp_path / "plain.py"
    script.write_text(
        "import math\nfrom agrosim.studies.beside import Beside\n"
        "with Beside(math.comb, 10, 3) as b:\n    print(b.result())\n"
    )
    r = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, env=env(), timeout=120
    )
    assert r.returncode == 0 and r.stdout.strip() == "120", r.stderr


def test_it_ends_when_its_parent_is_killed(tmp_path):
    code = (
        "import time, sys\nfrom agrosim.studies.beside import Beside\n"
        "b = Beside(time.sleep, 600)\nprint(b._process.pid, flush=True)\ntime.sleep(600)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, env=env())
    assert p.stdout is not None
    child = int(p.stdout.readline())
    p.kill()
    p.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            state = open(f"/proc/{child}/stat").read().rsplit(")", 1)[1].split()[0]
        except OSError:
            break
        if state == "Z":
            break
        time.sleep(0.05)
    else:
        pytest.fail(f"process {child} outlived its killed parent")


def test_while_it_runs_this_process_takes_the_other_half():
    with budget.limits(memory_bytes=1000):
        before = budget.current()
        with Beside(math.factorial, 3) as b:
            now = budget.current()
            assert now.kernel_threads == max(1, budget.available_cores() // 2)
            assert now.memory_share == 0.5
            b.result()
            assert budget.current() == before  # done: the whole limit again
        assert budget.current() == before


def test_it_imports_what_this_process_would_whatever_the_folder_holds(tmp_path):
    (tmp_path / "numpy.py").write_text("raise SystemExit('the wrong numpy')\n")
    (tmp_path / "pickle.py").write_text("raise SystemExit('the wrong pickle')\n")
    code = (
        "import math\nfrom agrosim.studies.beside import Beside\n"
        "with Beside(math.comb, 6, 2) as b:\n    print(b.result())\n"
    )
    r = subprocess.run(
        [sys.executable, "-I", "-c", code], capture_output=True, text=True, cwd=tmp_path,
        env={**env(), "PYTHONPATH": str(tmp_path)}, timeout=120,
    )  # fmt: skip
    assert r.returncode == 0 and r.stdout.strip() == "15", r.stderr


def test_it_outlives_the_thread_that_started_it():
    import threading

    box = {}

    def start() -> None:
        box["b"] = Beside(time.sleep, 1.5)

    t = threading.Thread(target=start)
    t.start()
    t.join()
    with box["b"] as b:
        assert b.result() is None

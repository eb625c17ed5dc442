"""Sweep benchmark: measures, in one run on this machine, the figures of the sweep path.

Run: ``python benchmarks/sweep_benchmark.py [--cases N] [--memory-cases M]``.

Everything is variant III's path (T = 0.6 s + 0.5 s tail) at MuJoCo's default step of 0.25 ms;
cases differ in v_max (16 values, so 16 distinct trajectories) and drive stiffness, so every case
is its own MjModel. Throughput is trajectory-steps per second: cases × integration steps at
0.25 ms, divided by wall time. Ratios are against baselines measured in the same run, since these
machines are shared and noisy.
"""

from __future__ import annotations

import argparse
import gc
import resource
import time
from dataclasses import replace

import mujoco
import numpy as np

from agrosim import choices, engines
from agrosim.control.command import clear_cache
from agrosim.engines.mujoco import initial_state, prepare_model, step_controls
from agrosim.engines.sampling import sample_times
from agrosim.plan import build_plan
from agrosim.scenario import variant

DT = choices.MUJOCO_TIMESTEP_S


def cases(n: int) -> list:
    vmax = np.linspace(2.0, 3.71, 16)
    k = np.linspace(15000, 40000, max(1, n // 16 + 1))
    out = [
        variant("III", vmax_mps=float(v), amax_mps2=5 * float(v), stiffness_nm_per_rad=float(kk))
        for kk in k
        for v in vmax
    ]
    return out[:n]


def steps_of(scenarios) -> int:
    end = max(s.end_time_s for s in scenarios)
    return len(scenarios) * ((sample_times(end, 1e-3).size - 1) * 4 + 1)


def rss_mb() -> float:
    """The process's peak resident memory so far [MB] (``ru_maxrss``)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def current_rss_mb() -> float:
    """The process's resident memory now [MB] (Linux's ``/proc/self/statm``)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20


def timed(f, repeat=3):
    best = float("inf")
    for _ in range(repeat):
        gc.collect()
        t = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t)
    return best, out


README_ROWS = (
    ("sweep2", "MuJoCo sweep path", "{:.2e} trajectory-steps/s", "—"),
    ("ceiling", "… against the raw `rollout` ceiling (precomputed controls)", "{:.2f}", "≥ 0.80"),
    ("threads", "… 2 threads against 1 thread", "{:.2f}×", "≥ 1.7×"),
    ("python", "… against a Python `mj_step` loop", "{:.1f}×", "—"),
    ("batched", "batched analytic engine (numba RK4, same step)", "{:.2e} trajectory-steps/s", "—"),
    ("batched_vs_mujoco", "… against the 2-thread MuJoCo sweep path", "{:.1f}×", "≥ 4×"),
    ("batched_vs_ivp", "… against one scipy `solve_ivp` per case", "{:.0f}×", "—"),
    (
        "two_inertia",
        "… with two-inertia drives (switch-aware RK4, same grid and step), against the paper "
        "drive's",
        "{:.2f}",
        "≥ 0.50",
    ),
    ("build_share", "trajectory building, cold, share of a sweep", "{:.1f} %", "< 10 %"),
    (
        "memory",
        "{memory_cases} cases of variant III in chunks of 32: peak RSS, growth of the current RSS "
        "after chunk 4",
        "{:.0f} MB, {:+.0f} MB",
        "no growth",
    ),
)
"""The README's table: (figure, label, format of the measured value, target)."""


def readme_table(figures: dict[str, float | tuple[float, ...]], memory_cases: int) -> str:
    """The README's benchmark table from the figures this script measured."""
    lines = ["| figure | measured | target |", "|---|---|---|"]
    for key, label, fmt, target in README_ROWS:
        value = figures[key]
        measured = fmt.format(*value) if isinstance(value, tuple) else fmt.format(value)
        name = label.format(memory_cases=f"{memory_cases:,}".replace(",", " "))
        lines.append(f"| {name} | {measured.replace('e+0', 'e')} | {target} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=256)
    ap.add_argument("--memory-cases", type=int, default=10000)
    a = ap.parse_args()
    sc = cases(a.cases)
    nsteps = steps_of(sc)
    print(
        f"{len(sc)} cases of variant III's path, {nsteps / len(sc):.0f} steps of {DT * 1e3:g} ms"
        f" each; {mujoco.__version__=}"
    )

    # (a) MuJoCo sweep path, 2 threads and 1 thread, against the raw rollout ceiling.
    mj2 = engines.get("mujoco", nthread=2)
    mj2.simulate_batch(sc[:4])  # warm caches of the compiled model
    clear_cache()
    t_cold = time.perf_counter()
    mj2.simulate_batch(sc)
    t_sweep_cold = time.perf_counter() - t_cold
    end = max(s.end_time_s for s in sc)
    nstep = (sample_times(end, 1e-3).size - 1) * 4 + 1
    plans = [build_plan(s) for s in sc]
    models = [prepare_model(p) for p in plans]
    ctrl = np.stack([step_controls(p, DT, nstep) for p in plans])
    x0 = np.stack(
        [
            initial_state(m, p.q0, ctrl[i, 0])
            for i, (m, p) in enumerate(zip(models, plans, strict=True))
        ]
    )
    # Sweep path and raw ceiling alternate, best of five each, both on one persistent pool.
    t_sweep2 = t_raw = float("inf")
    with mj2:
        pool = mj2.pool()
        datas = [mujoco.MjData(models[0]) for _ in range(2)]
        state = np.empty((len(sc), nstep, x0.shape[1]))
        sens = np.empty((len(sc), nstep, 3))
        for _ in range(5):
            t_sweep2 = min(t_sweep2, timed(lambda: mj2.simulate_batch(sc), 1)[0])
            t_raw = min(
                t_raw,
                timed(
                    lambda: pool.rollout(models, datas, x0, ctrl, state=state, sensordata=sens), 1
                )[0],
            )
    with engines.get("mujoco", nthread=1) as mj1:
        t_sweep1, _ = timed(lambda: mj1.simulate_batch(sc), repeat=2)
    # A plain Python mj_step loop over the same cases (a subset: it is slow).
    sub = 8
    d = mujoco.MjData(models[0])

    def python_loop():
        for i in range(sub):
            mujoco.mj_setState(models[i], d, x0[i], mujoco.mjtState.mjSTATE_FULLPHYSICS)
            for j in range(nstep):
                d.ctrl[:] = ctrl[i, j]
                mujoco.mj_step(models[i], d)
                _ = d.sensordata[0]

    t_py, _ = timed(python_loop, repeat=1)
    sps = {
        "sweep2": nsteps / t_sweep2,
        "sweep1": nsteps / t_sweep1,
        "raw": nsteps / t_raw,
        "python": sub * nstep / t_py,
    }
    print("\n(a) MuJoCo sweep path [trajectory-steps/s]")
    print(f"  sweep path, 2 threads   {sps['sweep2']:12.3e}")
    print(f"  sweep path, 1 thread    {sps['sweep1']:12.3e}")
    print(f"  raw rollout ceiling     {sps['raw']:12.3e}   (precomputed controls, 2 threads)")
    print(f"  Python mj_step loop     {sps['python']:12.3e}   ({sub} cases)")
    r_ceiling = sps["sweep2"] / sps["raw"]
    r_threads = sps["sweep2"] / sps["sweep1"]
    print(
        f"  sweep / ceiling = {r_ceiling:.2f} (target ≥ 0.80), 2 threads / 1 thread = "
        f"{r_threads:.2f} (target ≥ 1.7), sweep / Python loop = {sps['sweep2'] / sps['python']:.1f}"
    )

    # (b) Batched analytic engine, at MuJoCo's step, and one scipy solve_ivp per case.
    rk4_dt = engines.get("analytic-rk4", timestep_s=DT)
    rk4 = engines.get("analytic-rk4")
    rk4_dt.simulate_batch(sc[:2])  # compile (cached on disk after the first run)
    t_an, _ = timed(lambda: rk4_dt.simulate_batch(sc))
    t_an_default, _ = timed(lambda: rk4.simulate_batch(sc))
    nsc = 3
    adaptive = engines.get("analytic", solver="scipy")
    t_ivp, _ = timed(lambda: [adaptive.simulate(s) for s in sc[:nsc]], repeat=1)
    sps_an, sps_ivp = nsteps / t_an, nsc * nstep / t_ivp
    print("\n(b) batched analytic engine [trajectory-steps/s, steps of 0.25 ms]")
    print(
        f"  batched RK4 (numba)     {sps_an:12.3e}   (at its default 0.5 ms step: "
        f"{nsteps / t_an_default:.3e} equivalent)"
    )
    print(f"  scipy solve_ivp / case  {sps_ivp:12.3e}   ({nsc} cases, DOP853 rtol 1e-10)")
    print(
        f"  batched / MuJoCo sweep (2 threads) = {sps_an / sps['sweep2']:.2f} (target ≥ 4), "
        f"batched / solve_ivp = {sps_an / sps_ivp:.0f}"
    )

    # (b2) The batched engine with two-inertia drives on the same grid (k: the transmission's).
    from agrosim.studies.drives import preset

    drive = preset()
    sc2 = [replace(s, drive=drive) for s in sc]
    rk4_dt.simulate_batch(sc2)  # compile, and build the plans' caches as for the paper's
    t_paper = t_two = float("inf")
    for _ in range(5):  # alternating, best of each: the machine is shared
        t_paper = min(t_paper, timed(lambda: rk4_dt.simulate_batch(sc), 1)[0])
        t_two = min(t_two, timed(lambda: rk4_dt.simulate_batch(sc2), 1)[0])
    sps_two, sps_paper = nsteps / t_two, nsteps / t_paper  # measured alternately, same run
    print("\n(b2) batched engine, two-inertia drives (switch-aware RK4, same grid and step)")
    print(
        f"  two-inertia drives      {sps_two:12.3e}   trajectory-steps/s: "
        f"{sps_two / sps_paper:.2f} of the paper drive's (target ≥ 0.50)"
    )

    # (c) Trajectory building as a share of the sweep.
    clear_cache()
    t0 = time.perf_counter()
    for s in sc:
        p = build_plan(s)
        step_controls(p, DT, nstep)
        p.p_cmd(sample_times(end, 1e-3))
    t_build = time.perf_counter() - t0
    print("\n(c) trajectory building")
    print(
        f"  cold build of {len(sc)} cases' controls: {t_build:.3f} s = "
        f"{100 * t_build / t_sweep_cold:.1f} % of a cold sweep ({t_sweep_cold:.2f} s) "
        "(target < 10 %)"
    )

    # (d) Memory: many chunks of variant III, the peak and the current RSS after each. The
    # peak records the largest transient; a leak shows as the current RSS growing chunk by chunk.
    big = cases(a.memory_cases)
    rss, now = [], []
    t0 = time.perf_counter()
    with engines.get("mujoco", nthread=2) as mj:
        for lo in range(0, len(big), 32):
            mj.simulate_batch(big[lo : lo + 32])
            rss.append(rss_mb())
            now.append(current_rss_mb())
    took = time.perf_counter() - t0
    k = min(len(rss) - 1, 3)
    print("\n(d) memory")
    print(
        f"  {len(big)} cases in chunks of 32 in {took:.1f} s: peak RSS {max(rss):.0f} MB (after "
        f"chunk 4 {rss[k]:.0f} MB); current RSS after chunk 4 {now[k]:.0f} MB, after the last "
        f"{now[-1]:.0f} MB (growth {now[-1] - now[k]:+.0f} MB), between {min(now[k:]):.0f} and "
        f"{max(now[k:]):.0f} MB from chunk 4 on"
    )
    figures: dict[str, float | tuple[float, ...]] = {
        "sweep2": sps["sweep2"],
        "ceiling": r_ceiling,
        "threads": r_threads,
        "python": sps["sweep2"] / sps["python"],
        "batched": sps_an,
        "batched_vs_mujoco": sps_an / sps["sweep2"],
        "batched_vs_ivp": sps_an / sps_ivp,
        "two_inertia": sps_two / sps_paper,
        "build_share": 100 * t_build / t_sweep_cold,
        "memory": (max(rss), now[-1] - now[k]),
    }
    print("\nREADME table:\n")
    print(readme_table(figures, len(big)))


if __name__ == "__main__":
    main()

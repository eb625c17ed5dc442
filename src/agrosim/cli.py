"""The ``agrosim`` command line.

Every user error ends as one line on stderr, ``agrosim: error: …``, and exit code 2.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from agrosim.compensation import COMPENSATIONS
from agrosim.drives import DAMPING_READINGS, DEFAULT_DAMPING
from agrosim.errors import AgrosimError
from agrosim.scenario import TABLE1_VARIANTS, Scenario, load_scenario, variant

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line, like every other agrosim error."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"agrosim: error: {message} (see '{self.prog} --help')\n")


def _scenario_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("scenario (a Table 1 variant, a TOML file, or flags)")
    src = g.add_mutually_exclusive_group()
    src.add_argument("--variant", choices=list(TABLE1_VARIANTS), help="Table 1 variant")
    src.add_argument("--scenario", metavar="FILE.toml", help="scenario file (Scenario fields)")
    g.add_argument("--start", nargs=3, type=float, metavar=("X", "Y", "Z"), help="start of P [m]")
    g.add_argument("--end", nargs=3, type=float, metavar=("X", "Y", "Z"), help="end of P [m]")
    g.add_argument("--vmax", type=float, help="max speed of P [m/s]")
    g.add_argument("--amax", type=float, help="max acceleration of P [m/s²]")
    g.add_argument("--stiffness", type=float, help="drive stiffness k [N·m/rad] (default: model)")
    g.add_argument(
        "--damping-coefficient", type=float, help="drive damping c [N·m·s/rad] (default: model)"
    )
    g.add_argument(
        "--damping", choices=DAMPING_READINGS, help=f"damper reading (default {DEFAULT_DAMPING})"
    )
    g.add_argument("--tail", type=float, help="settling time after the motion [s] (default 0.5)")
    g.add_argument("--branch", choices=("up", "down"), help="IK branch (default up)")
    g.add_argument(
        "--initial",
        choices=("equilibrium", "undeflected"),
        help="initial state (default equilibrium)",
    )
    g.add_argument(
        "--profile", choices=("trapezoid", "sine"), help="speed profile (default trapezoid)"
    )
    _control_args(g, many=False)


def _control_args(g: argparse._ArgumentGroup, many: bool) -> None:
    """Flags of the command-shaping remedies and of the controller's model error."""
    g.add_argument(
        "--compensation",
        choices=COMPENSATIONS,
        nargs="+" if many else None,
        help="drive command shaping (default none, the paper's setup)",
    )
    g.add_argument(
        "--controller-mass-scale",
        type=float,
        help="controller's link masses / true ones (model error; default 1)",
    )
    g.add_argument(
        "--controller-stiffness-scale",
        type=float,
        help="controller's drive stiffness / true one (model error; default 1)",
    )
    if not many:
        g.add_argument("--feedback-gain", type=float, help="γ of --compensation feedback")


FLAG_FIELDS = {
    "start": "start_m",
    "end": "end_m",
    "vmax": "vmax_mps",
    "amax": "amax_mps2",
    "stiffness": "stiffness_nm_per_rad",
    "damping_coefficient": "damping_nms_per_rad",
    "damping": "damping",
    "tail": "tail_s",
    "branch": "branch",
    "initial": "initial",
    "profile": "profile",
    "compensation": "compensation",
    "controller_mass_scale": "controller_mass_scale",
    "controller_stiffness_scale": "controller_stiffness_scale",
    "feedback_gain": "feedback_gain",
}


def scenario_from_args(a: argparse.Namespace) -> Scenario:
    """Build the scenario: a variant or file as the base, flags override its fields."""
    changes: dict[str, Any] = {
        f: getattr(a, k) for k, f in FLAG_FIELDS.items() if getattr(a, k) is not None
    }
    for key in ("start_m", "end_m"):
        if key in changes:
            changes[key] = tuple(changes[key])
    if a.scenario:
        base = load_scenario(a.scenario)
        from dataclasses import replace

        return replace(base, **changes)
    if a.variant:
        return variant(a.variant, **changes)
    if "vmax_mps" not in changes or "amax_mps2" not in changes:
        raise AgrosimError(
            "give --variant I|II|III, --scenario FILE.toml, or both --vmax and "
            "--amax (with --start/--end, default Table 1's path)"
        )
    return Scenario(**changes)


def check_speeds(s: Scenario, model: str | None, strict: bool) -> None:
    """Warn (or, with ``--strict``, fail) when a joint is commanded faster than 2π rad/s."""
    from agrosim.checks import joint_speed_excess
    from agrosim.model import load_parameters

    arm = load_parameters(model)
    s.check(arm)
    for excess in joint_speed_excess(arm, s):
        if strict:
            raise AgrosimError(f"{excess} (--strict)")
        print(f"agrosim: warning: {excess}", file=sys.stderr)


def cmd_simulate(a: argparse.Namespace) -> int:
    """Run one scenario on one engine, print the max errors, write the run's files."""
    from agrosim.engines import simulate_analytic, simulate_mujoco
    from agrosim.output import check_output_dir, write_run
    from agrosim.plots import plot_errors

    s = scenario_from_args(a)
    if a.out:
        check_output_dir(a.out)
    check_speeds(s, a.model, a.strict)
    if a.engine == "mujoco":
        r = simulate_mujoco(
            s, a.model, timestep_s=a.timestep, integrator=a.integrator, payload_kg=a.payload
        )
        how = f"{a.integrator}, step {a.timestep * 1e3:g} ms"
    else:
        r = simulate_analytic(s, a.model, equations=a.equations, payload_kg=a.payload)
        how = f"DOP853, {a.equations} equations"
    print(
        f"variant {s.name} · engine {r.engine} ({how}) · damping {s.damping} · {s.profile} · "
        f"T = {r.duration_s:.4f} s + tail {s.tail_s:g} s"
        + (f" · compensation {s.compensation}" if s.compensation != "none" else "")
        + (f" · payload {a.payload:g} kg" if a.payload else "")
    )
    print(format_table(r.summary()))
    if a.out:
        write_run(a.out, r, plot_errors)
        print(f"wrote {Path(a.out) / 'timeseries.csv'}, summary.json, errors.png")
    return 0


def cmd_validate(a: argparse.Namespace) -> int:
    """Run the Pinocchio audit and write the errata table."""
    from agrosim.output import check_output_dir
    from agrosim.validate import write_validation

    check_output_dir(a.out)
    report = write_validation(a.out, a.model)
    width = max(len(it["id"]) for it in report["items"])
    for it in report["items"]:
        print(
            f"{it['id']:<{width}}  {it['status']:<9s}  max rel error {it['max_rel_error']:.2e}"
            + (f"  (corrected: {it['corrected_max_rel_error']:.2e})" if it["corrected"] else "")
        )
    worst = max(
        v["max_rel"]
        for k, v in report["three_way"]["pairs"].items()
        if not k.startswith("file_vs_paper")
    )
    print(f"three-way agreement (MuJoCo, analytic vs Pinocchio; M, G, h): max rel {worst:.2e}")
    print(f"wrote {Path(a.out) / 'pinocchio_check.json'}, pinocchio_check.md")
    return 0


def cmd_reproduce(a: argparse.Namespace) -> int:
    """Run the paper's study end to end and write the report."""
    from agrosim.output import check_output_dir
    from agrosim.report import Report
    from agrosim.reproduce import headline_table, run_reproduction

    check_output_dir(a.out)
    summary = run_reproduction(a.out, progress=not a.quiet, compensation=a.compensation)
    rep = Report("")
    rep.table(*headline_table(summary["headline"]))
    print("\n".join(rep.markdown().splitlines()[2:]).strip())
    for c in summary["claims"]:
        print(f"- {c['claim']}: {c['verdict']}")
    print(f"reproduced all three within 5 %: {'yes' if summary['any_within_5_percent'] else 'no'}")
    print(f"took {summary['elapsed_s']:.1f} s; wrote {Path(a.out) / 'report.md'}, report.html")
    return 0


def cmd_sweep(a: argparse.Namespace) -> int:
    """Run a parameter grid and write results.csv and its plots."""
    from tqdm import tqdm

    from agrosim.output import check_output_dir, staged_output
    from agrosim.sweep import SweepGrid, load_grid, plot_sweep, run_sweep, write_results

    check_output_dir(a.out)
    if a.grid:
        grid = load_grid(a.grid)
    else:
        if not a.vmax:
            raise AgrosimError("give --vmax V [V ...] (and --amax or --amax-ratio), or --grid")
        grid = SweepGrid(
            vmax_mps=tuple(a.vmax),
            amax_mps2=tuple(a.amax) if a.amax else None,
            amax_ratio=a.amax_ratio,
            stiffness_nm_per_rad=tuple(a.stiffness) if a.stiffness else (None,),
            damping_nms_per_rad=tuple(a.damping_coefficient) if a.damping_coefficient else (None,),
            damping=tuple(a.damping) if a.damping else (DEFAULT_DAMPING,),
            payload_kg=tuple(a.payload) if a.payload else (0.0,),
            start_m=tuple(tuple(p) for p in a.start) if a.start else SweepGrid.start_m,
            end_m=tuple(tuple(p) for p in a.end) if a.end else SweepGrid.end_m,
            profile=a.profile,
            branch=a.branch,
            initial=a.initial,
            tail_s=a.tail,
            engine=a.engine,
            compensation=tuple(a.compensation) if a.compensation else ("none",),
            controller_mass_scale=a.controller_mass_scale or 1.0,
            controller_stiffness_scale=a.controller_stiffness_scale or 1.0,
        )
    n = len(grid.cases())
    where = f"Dask at {a.scheduler}" if a.scheduler else "this process"
    print(f"sweep: {n} cases on {grid.engine} in {where}; swept: {', '.join(grid.swept) or '—'}")
    with tqdm(total=n, unit="case", disable=a.quiet, desc="sweep") as bar:
        rows = run_sweep(grid, a.chunk_size, a.model, a.scheduler, a.threads, bar.update)
    with staged_output(a.out) as tmp:
        write_results(tmp / "results.csv", rows)
        plots = plot_sweep(rows, grid, tmp, tuple(a.heatmap) if a.heatmap else None)
    worst = max(rows, key=lambda r: max(r[f"max_abs_error_{x}_m"] for x in "xyz"))
    print(
        f"largest error: case {worst['case']} (v_max {worst['vmax_mps']:g} m/s): max |Δp| = "
        + ", ".join(f"{1e3 * worst[f'max_abs_error_{x}_m']:.3f}" for x in "xyz")
        + " mm"
    )
    print(f"wrote {Path(a.out) / 'results.csv'}, " + ", ".join(plots))
    return 0


def cmd_render(a: argparse.Namespace) -> int:
    """Simulate one scenario and write its video, GIF and key frames."""
    from agrosim.engines import simulate_mujoco
    from agrosim.output import check_output_dir, staged_output
    from agrosim.render import RenderSettings, render_run

    s = scenario_from_args(a)
    settings = RenderSettings(a.width, a.height, a.fps, a.magnify)
    check_output_dir(a.out)
    r = simulate_mujoco(s, a.model)
    with staged_output(a.out) as tmp:
        names = render_run(r, tmp, settings)
    print(
        f"rendered variant {s.name}: {int(r.t[-1] * a.fps) + 1} frames at {a.fps} fps, "
        f"{a.width}×{a.height}, deflection ×{a.magnify:g} (OpenGL: {os.environ['MUJOCO_GL']})"
    )
    print(f"wrote {Path(a.out) / names[0]}, " + ", ".join(names[1:]))
    return 0


def cmd_view(a: argparse.Namespace) -> int:
    """Play one scenario in MuJoCo's passive viewer."""
    from agrosim.view import view

    s = scenario_from_args(a)
    print(
        f"viewer opened: variant {s.name}, T = {s.duration_s:.3f} s + tail {s.tail_s:g} s",
        flush=True,
    )
    stats = view(s, seconds=a.seconds, realtime=not a.fast, loop=a.loop)
    print(f"stepped {stats.steps} steps, {stats.frames} frames, t = {stats.sim_time_s:.3f} s")
    print("viewer closed")
    return 0


def format_table(summary: dict[str, Any]) -> str:
    """The short table of max errors that ``simulate`` prints, in [mm]."""
    rows = [
        ("max |Δp| during motion", summary["max_abs_error_motion_m"]),
        ("max |Δp| with tail", summary["max_abs_error_all_m"]),
        ("Δp at the end", summary["final_error_m"]),
    ]
    lines = [f"{'':24s}{'x [mm]':>10s}{'y [mm]':>10s}{'z [mm]':>10s}"]
    for label, v in rows:
        lines.append(f"{label:24s}" + "".join(f"{1e3 * x:10.4f}" for x in np.asarray(v)))
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``agrosim`` and its subcommands."""
    from agrosim.engines import ENGINES
    from agrosim.engines.mujoco import DEFAULT_INTEGRATOR, DEFAULT_TIMESTEP_S

    parser = _Parser(prog="agrosim", description="Simulate the paper's compliant RRR agro-robot.")
    parser.add_argument("--model", help="MJCF model of the arm (default models/agrorobot.xml)")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("simulate", help="simulate one scenario on one engine")
    _scenario_args(p)
    p.add_argument("--engine", choices=ENGINES, default="mujoco")
    p.add_argument(
        "--integrator",
        choices=("RK4", "implicitfast", "Euler", "implicit"),
        default=DEFAULT_INTEGRATOR,
        help="MuJoCo integrator (default %(default)s)",
    )
    p.add_argument(
        "--timestep",
        type=float,
        default=DEFAULT_TIMESTEP_S,
        help="MuJoCo step [s] (default %(default)s)",
    )
    p.add_argument(
        "--equations",
        choices=("derived", "printed"),
        default="derived",
        help="analytic engine: verified derivation or eqs (1)-(3) as printed",
    )
    p.add_argument(
        "--payload",
        type=float,
        default=0.0,
        help="point mass at P [kg], unknown to any command shaping (default 0)",
    )
    p.add_argument("--out", metavar="DIR", help="write timeseries.csv, summary.json, errors.png")
    p.add_argument(
        "--strict",
        action="store_true",
        help="fail, instead of warning, when a joint exceeds 2π rad/s",
    )
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("sweep", help="run a grid of cases fast (rollout or batched engine)")
    g = p.add_argument_group("grid (or --grid FILE.toml with the same names)")
    g.add_argument("--grid", metavar="FILE.toml", help="grid file (SweepGrid fields)")
    g.add_argument("--vmax", type=float, nargs="+", help="max speeds of P [m/s]")
    amax = g.add_mutually_exclusive_group()
    amax.add_argument("--amax", type=float, nargs="+", help="max accelerations [m/s²]")
    amax.add_argument("--amax-ratio", type=float, help="a_max = R·v_max [1/s]")
    g.add_argument("--stiffness", type=float, nargs="+", help="drive stiffness k [N·m/rad]")
    g.add_argument(
        "--damping-coefficient", type=float, nargs="+", help="drive damping c [N·m·s/rad]"
    )
    g.add_argument("--damping", choices=DAMPING_READINGS, nargs="+", help="damper readings")
    g.add_argument("--payload", type=float, nargs="+", help="point mass at P [kg]")
    g.add_argument(
        "--start",
        type=float,
        nargs=3,
        action="append",
        metavar=("X", "Y", "Z"),
        help="start of P [m] (repeat for several)",
    )
    g.add_argument(
        "--end",
        type=float,
        nargs=3,
        action="append",
        metavar=("X", "Y", "Z"),
        help="end of P [m] (repeat for several)",
    )
    g.add_argument("--profile", choices=("trapezoid", "sine"), default="trapezoid")
    g.add_argument("--branch", choices=("up", "down"), default="up")
    g.add_argument("--initial", choices=("equilibrium", "undeflected"), default="equilibrium")
    g.add_argument("--tail", type=float, default=0.5, help="settling time [s]")
    _control_args(g, many=True)
    p.add_argument("--engine", choices=ENGINES, default="mujoco")
    p.add_argument("--chunk-size", type=int, help="cases per batched call")
    p.add_argument("--threads", type=int, help="rollout threads (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--heatmap", nargs=2, metavar=("P1", "P2"), help="parameters of the heat map")
    p.add_argument("--out", metavar="DIR", required=True, help="write results.csv and plots")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("render", help="headless video of a run (MP4, GIF, key frames)")
    _scenario_args(p)
    p.add_argument("--magnify", type=float, default=1.0, help="draw the deflection ×N")
    p.add_argument("--width", type=int, default=960, help="frame width [px] (even)")
    p.add_argument("--height", type=int, default=540, help="frame height [px] (even)")
    p.add_argument("--fps", type=int, default=30, help="frames per simulated second")
    p.add_argument("--out", metavar="DIR", required=True, help="write render.mp4, .gif, PNGs")
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("view", help="play a run in MuJoCo's passive viewer (needs a display)")
    _scenario_args(p)
    p.add_argument("--seconds", type=float, help="close after this much wall time [s]")
    p.add_argument("--loop", action="store_true", help="replay the run until closed")
    p.add_argument("--fast", action="store_true", help="as fast as possible, not real time")
    p.set_defaults(func=cmd_view)

    p = sub.add_parser("reproduce", help="the paper's study end to end, with its report")
    p.add_argument("--out", metavar="DIR", required=True, help="write report.md, report.html")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.add_argument(
        "--compensation",
        choices=COMPENSATIONS,
        default="none",
        help="drive command shaping of the Table 1 runs (default none, the paper's)",
    )
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("validate", help="audit the paper's equations with Pinocchio")
    p.add_argument(
        "--out",
        metavar="DIR",
        required=True,
        help="write pinocchio_check.json and pinocchio_check.md",
    )
    p.set_defaults(func=cmd_validate)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``agrosim``; returns the exit code."""
    parser = build_parser()
    a = parser.parse_args(argv)
    if a.command == "render" and not os.environ.get("MUJOCO_GL"):
        # MuJoCo fixes its OpenGL backend when first imported (already done here): pick one
        # that works on this machine and run the command again in a process that uses it.
        try:
            from agrosim.render import choose_backend

            backend = choose_backend()
        except AgrosimError as exc:
            print(f"agrosim: error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        args = list(argv) if argv is not None else sys.argv[1:]
        env = {**os.environ, "MUJOCO_GL": backend}
        return subprocess.run(
            [sys.executable, "-m", "agrosim.cli", *args], env=env, check=False
        ).returncode
    try:
        return int(a.func(a))
    except AgrosimError as exc:
        print(f"agrosim: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:  # a write that failed after the checks (disk full, vanished folder)
        print(f"agrosim: error: {exc.strerror}: {exc.filename}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())

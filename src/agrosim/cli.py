"""The ``agrosim`` command line.

Every user error ends as one line on stderr, ``agrosim: error: …``, and exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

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
        r = simulate_mujoco(s, a.model, timestep_s=a.timestep, integrator=a.integrator)
        how = f"{a.integrator}, step {a.timestep * 1e3:g} ms"
    else:
        r = simulate_analytic(s, a.model, equations=a.equations)
        how = f"DOP853, {a.equations} equations"
    print(
        f"variant {s.name} · engine {r.engine} ({how}) · damping {s.damping} · {s.profile} · "
        f"T = {r.duration_s:.4f} s + tail {s.tail_s:g} s"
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
    summary = run_reproduction(a.out, progress=not a.quiet)
    rep = Report("")
    rep.table(*headline_table(summary["headline"]))
    print("\n".join(rep.markdown().splitlines()[2:]).strip())
    for c in summary["claims"]:
        print(f"- {c['claim']}: {c['verdict']}")
    print(f"reproduced all three within 5 %: {'yes' if summary['any_within_5_percent'] else 'no'}")
    print(f"took {summary['elapsed_s']:.1f} s; wrote {Path(a.out) / 'report.md'}, report.html")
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
    from agrosim.engines.mujoco import DEFAULT_INTEGRATOR, DEFAULT_TIMESTEP_S

    parser = _Parser(prog="agrosim", description="Simulate the paper's compliant RRR agro-robot.")
    parser.add_argument("--model", help="MJCF model of the arm (default models/agrorobot.xml)")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("simulate", help="simulate one scenario on one engine")
    _scenario_args(p)
    p.add_argument("--engine", choices=("mujoco", "analytic"), default="mujoco")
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
    p.add_argument("--out", metavar="DIR", help="write timeseries.csv, summary.json, errors.png")
    p.add_argument(
        "--strict",
        action="store_true",
        help="fail, instead of warning, when a joint exceeds 2π rad/s",
    )
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("reproduce", help="the paper's study end to end, with its report")
    p.add_argument("--out", metavar="DIR", required=True, help="write report.md, report.html")
    p.add_argument("--quiet", action="store_true", help="no progress display")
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

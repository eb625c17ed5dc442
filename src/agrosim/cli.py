"""The ``agrosim`` command line.

Arguments are parsed and checked before anything heavy (MuJoCo, Pinocchio, numba, Dask,
matplotlib) is imported; each command imports what it uses. Every user error ends as one line on
stderr, ``agrosim: error: …``, and exit code 2. SIGINT, SIGTERM and SIGHUP stop a command at
once: its workers and children are stopped, what it staged is removed, the output folder keeps
what it held, and it exits with one line and 128 + the signal's number (130, 143, 129).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from agrosim import __version__, choices
from agrosim.choices import (
    BRANCH,
    COMPENSATION,
    DAMPER,
    DRIVE,
    DRIVE_PRESETS,
    ENGINE,
    EQUATIONS,
    INITIAL,
    INTEGRATOR,
    PROFILE,
    SHAPER,
    SHAPER_POSE,
    TABLE1_VARIANTS,
    compensation_specs,
    split_compensation,
)
from agrosim.errors import AgrosimError, LimitError, ScenarioError

if TYPE_CHECKING:
    from agrosim.outputs.files import OutputFolder
    from agrosim.plan import Plan
    from agrosim.scenario import Scenario

EXIT_USAGE = 2
EXIT_INTERNAL = 70
"""A bug in agrosim (``EX_SOFTWARE``): one line, and the traceback with $AGROSIM_TRACEBACK=1."""
EXIT_BROKEN_PIPE = 128 + 13
SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)
"""The signals that stop a command cleanly."""


class Interrupted(BaseException):
    """A signal asked the command to stop.

    A ``BaseException``, like ``KeyboardInterrupt``, so that no ``except Exception`` on the way
    swallows it.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


_stopping: int | None = None


def _on_signal(signum: int, _frame: object) -> None:
    global _stopping
    from agrosim.outputs import files

    if files.signals_held():  # files are being moved into place: stop right after
        files.hold_signal(signum)
        return
    if _stopping is not None:  # a second signal while stopping: remove what is staged, go
        files.emergency_cleanup()
        os._exit(128 + signum)
    _stopping = signum
    raise Interrupted(signum)


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line, like every other agrosim error."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("allow_abbrev", False)  # --damping must not mean --damping-coefficient
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"agrosim: error: {message} (see '{self.prog} --help')\n")


# --- Argument types: checked while parsing, before any heavy import ------------------------------


def _text(flag: str) -> Callable[[str], str]:
    def parse(value: str) -> str:
        if not value.strip():
            raise argparse.ArgumentTypeError(f"{flag} '' is empty; give a path")
        return value

    return parse


def _int(value: str) -> int:
    """``value`` as a whole number, or argparse's one-line error."""
    try:
        return int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not a whole number") from None


def _whole(flag: str) -> Callable[[str], int]:
    def parse(value: str) -> int:
        n = _int(value)
        if n < 1:
            raise argparse.ArgumentTypeError(f"{flag} = {n} is not allowed; use a whole number ≥ 1")
        return n

    return parse


def _threads(value: str) -> int:
    n = _int(value)
    from agrosim.scenario import budget

    try:
        return budget.check_threads(n, "--threads")
    except ScenarioError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _seconds(value: str) -> float:
    try:
        x = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not a number") from None
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"{x!r} s is not allowed; it must be finite and > 0")
    return x


def _checked(parse: str) -> Callable[[str], int]:
    """``agrosim.scenario.budget``'s ``parse`` as an argument type (imported when used)."""

    def wrapped(value: str) -> int:
        from agrosim.scenario import budget

        try:
            return int(getattr(budget, parse)(value))
        except ScenarioError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return wrapped


def _scheduler(value: str) -> str:
    from agrosim.studies.sweep import check_scheduler

    try:
        return check_scheduler(value)
    except ScenarioError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _choice_flag(g: Any, choice: choices.Choice, many: bool = False, **kw: Any) -> None:
    """A flag whose allowed values and default come from :mod:`agrosim.choices`."""
    g.add_argument(
        f"--{choice.name.replace('_', '-')}",
        choices=choice.values,
        nargs="+" if many else None,
        help=f"{choice.help} (default {choice.default})",
        **kw,
    )


def _drive_flag(g: Any) -> None:
    """``--drive``: the paper's drive, a shipped preset, or a drive file (choices.DRIVE)."""
    g.add_argument(
        "--drive",
        metavar="|".join([DRIVE.default, *DRIVE_PRESETS, "FILE.toml"]),
        help=f"{DRIVE.help} (default {DRIVE.default})",
    )


def _scenario_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("scenario (a Table 1 variant, a TOML file, or flags)")
    src = g.add_mutually_exclusive_group()
    src.add_argument("--variant", choices=list(TABLE1_VARIANTS), help="Table 1 variant")
    src.add_argument(
        "--scenario", metavar="FILE.toml", type=_text("--scenario"), help="scenario file"
    )
    g.add_argument("--start", nargs=3, type=float, metavar=("X", "Y", "Z"), help="start of P [m]")
    g.add_argument("--end", nargs=3, type=float, metavar=("X", "Y", "Z"), help="end of P [m]")
    g.add_argument("--vmax", type=float, help="max speed of P [m/s]")
    g.add_argument("--amax", type=float, help="max acceleration of P [m/s²]")
    g.add_argument(
        "--jmax",
        type=float,
        help="max jerk of P [m/s³] (scurve, smooth-jerk; default a_max/0.05 s)",
    )
    _drive_flag(g)
    g.add_argument(
        "--stiffness",
        type=float,
        help="drive (transmission) stiffness k [N·m/rad] (default: model or drive file)",
    )
    g.add_argument(
        "--damping-coefficient",
        type=float,
        help="drive damping c [N·m·s/rad]; with a two-inertia drive its transmission damping c_t",
    )
    _choice_flag(g, DAMPER)
    g.add_argument(
        "--payload", type=float, help="point mass at P [kg], unknown to any compensation"
    )
    g.add_argument(
        "--tail", type=float, help=f"settling time after the motion [s] (default {choices.TAIL_S})"
    )
    _choice_flag(g, BRANCH)
    _choice_flag(g, INITIAL)
    _choice_flag(g, PROFILE)
    _control_args(g, many=False)


def _pose_count(value: str) -> int:
    """``modes --path --samples``: 2 to :data:`~agrosim.choices.MODES_ALONG_MAX_SAMPLES` poses."""
    n = _int(value)
    if n < 2:
        raise argparse.ArgumentTypeError(f"{n} is too few; give at least 2")
    if n > choices.MODES_ALONG_MAX_SAMPLES:
        raise argparse.ArgumentTypeError(
            f"{n:,} poses is too many; give at most {choices.MODES_ALONG_MAX_SAMPLES:,} (a "
            "quadratic eigenvalue problem and a row of modes.json each)"
        )
    return n


def _compensation(value: str) -> str:
    """``--compensation``'s type: a compensation, or the shorthand ``shaped[:KIND]``."""
    from agrosim.errors import ScenarioError

    try:
        split_compensation(value)
    except ScenarioError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return value


def _compensation_flag(g: Any, many: bool = False) -> None:
    g.add_argument(
        "--compensation",
        type=_compensation,
        nargs="+" if many else None,
        metavar="COMPENSATION",
        help=f"{COMPENSATION.help}: {', '.join(compensation_specs())} (shaped means "
        f"--shaper {choices.DEFAULT_SHAPED_KIND}; default {COMPENSATION.default})",
    )


def _control_args(g: Any, many: bool) -> None:
    """Flags of the compensations, the input shaper and the controller's model error."""
    _compensation_flag(g, many=many)
    _choice_flag(g, SHAPER, many=many)
    _choice_flag(g, SHAPER_POSE)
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
        g.add_argument(
            "--feedback-gain",
            type=float,
            help=f"γ of --compensation feedback (default {choices.FEEDBACK_GAIN:g})",
        )


def _common_args(p: argparse.ArgumentParser, out: str | None, out_required: bool = True) -> None:
    """``--model``, the limits, and (for commands that write) ``--out`` and ``--force``."""
    p.add_argument(
        "--model",
        type=_text("--model"),
        default=argparse.SUPPRESS,
        help="MJCF model of the arm (default: the shipped one; also before the command)",
    )
    g = p.add_argument_group("limits (checked before anything is allocated)")
    g.add_argument(
        "--max-memory",
        metavar="SIZE",
        type=_checked("parse_size"),
        help="memory a run may use, e.g. 8G (default "
        f"{choices.MAX_MEMORY_BYTES / 2**30:g} GiB, or ${choices.MAX_MEMORY_ENV})",
    )
    g.add_argument(
        "--max-steps",
        metavar="N",
        type=_checked("parse_steps"),
        help=f"steps the adaptive engine may take per case (default {choices.MAX_ADAPTIVE_STEPS:,},"
        f" or ${choices.MAX_ADAPTIVE_STEPS_ENV})",
    )
    if out is not None:
        p.add_argument("--out", metavar="DIR", type=_text("--out"), required=out_required, help=out)
        p.add_argument(
            "--force",
            action="store_true",
            help="write into a folder that holds files of something else (they are kept)",
        )


FLAG_FIELDS = {
    "start": "start_m",
    "end": "end_m",
    "vmax": "vmax_mps",
    "amax": "amax_mps2",
    "jmax": "jmax_mps3",
    "stiffness": "stiffness_nm_per_rad",
    "damping_coefficient": "damping_nms_per_rad",
    "damper": "damper",
    "payload": "payload_kg",
    "tail": "tail_s",
    "branch": "branch",
    "initial": "initial",
    "profile": "profile",
    "compensation": "compensation",
    "shaper": "shaper",
    "shaper_pose": "shaper_pose",
    "controller_mass_scale": "controller_mass_scale",
    "controller_stiffness_scale": "controller_stiffness_scale",
    "feedback_gain": "feedback_gain",
}
"""Command-line flag (argparse dest) → scenario field."""


def scenario_from_args(a: argparse.Namespace) -> Scenario:
    """Build the scenario: a variant or file as the base, flags override its fields.

    Raises:
        ScenarioError: a value is out of range, or a flag has no effect on this scenario (the
            controller's model errors without a compensation, the feedback gain without
            feedback): nothing asked for is ignored silently.
    """
    from dataclasses import replace

    from agrosim.scenario import Scenario, load_scenario, variant

    changes: dict[str, Any] = {
        f: getattr(a, k) for k, f in FLAG_FIELDS.items() if getattr(a, k, None) is not None
    }
    for key in ("start_m", "end_m"):
        if key in changes:
            changes[key] = tuple(changes[key])
    if "compensation" in changes:
        comp, kind = split_compensation(changes["compensation"])
        if kind is not None:
            if changes.get("shaper", kind) != kind:
                raise AgrosimError(
                    f"--compensation {changes['compensation']} and --shaper {changes['shaper']} "
                    "name two shapers; give one"
                )
            changes["compensation"], changes["shaper"] = comp, kind
    if getattr(a, "drive", None) is not None:
        changes["drive"] = _drive(a)
    if a.scenario:
        s = replace(load_scenario(a.scenario), **changes)
    elif a.variant:
        s = variant(a.variant, **changes)
    elif "vmax_mps" not in changes or "amax_mps2" not in changes:
        raise AgrosimError(
            "give --variant I|II|III, --scenario FILE.toml, or both --vmax and "
            "--amax (with --start/--end, default Table 1's path)"
        )
    else:
        s = Scenario(**changes)
    _check_applies(a, [s.compensation], [s.shaper])
    return s


def _check_applies(
    a: argparse.Namespace, compensations: Sequence[str], shapers: Sequence[str]
) -> None:
    """Refuse the controller's flags when nothing in the run would read them."""
    comps, kinds = set(), set(shapers)
    for value in compensations:
        comp, kind = split_compensation(value)
        comps.add(comp)
        kinds |= {kind} if kind else set()
    if getattr(a, "feedback_gain", None) is not None and "feedback" not in comps:
        raise ScenarioError(
            f"--feedback-gain applies to --compensation feedback; this run's compensation is "
            f"{', '.join(sorted(comps))}"
        )
    if getattr(a, "shaper_pose", None) is not None and kinds <= {SHAPER.default}:
        raise ScenarioError(
            "--shaper-pose chooses the pose a shaper is designed at; this run has no shaper "
            f"(give --shaper {'|'.join(choices.shaper_kinds())} or --compensation …+shaped)"
        )
    for flag in ("controller_mass_scale", "controller_stiffness_scale"):
        if getattr(a, flag, None) is not None and comps == {"none"} and kinds <= {SHAPER.default}:
            raise ScenarioError(
                f"--{flag.replace('_', '-')} is the error of the controller's model, which a "
                "compensation or a shaper uses; it has no effect with --compensation none and no "
                f"--shaper (use {', '.join(COMPENSATION.values[1:])}, or a shaper)"
            )


def engine_settings(a: argparse.Namespace) -> dict[str, Any]:
    """The settings ``--engine`` takes from its flags (and only its own), checked."""
    from agrosim.engines.sampling import steps_per_sample

    settings: dict[str, Any] = {}
    owners = {
        "timestep": ("mujoco", "analytic-rk4"),
        "integrator": ("mujoco",),
        "equations": ("analytic", "analytic-rk4"),
    }
    for flag, engines in owners.items():
        value = getattr(a, flag)
        if value is None:
            continue
        if a.engine not in engines:
            raise AgrosimError(
                f"--{flag} applies to --engine {' or '.join(engines)}, not to {a.engine}"
            )
        settings["timestep_s" if flag == "timestep" else flag] = value
    if "timestep_s" in settings:
        steps_per_sample(choices.SAMPLE_PERIOD_S, settings["timestep_s"])
    return settings


def _warn(lines: Sequence[str], strict: bool) -> None:
    for line in lines:
        if strict:
            raise AgrosimError(f"{line} (--strict)")
        print(f"agrosim: warning: {line}", file=sys.stderr)


def plan_warnings(plan: Plan) -> list[str]:
    """What a user should know about a plan before trusting its numbers (one line each)."""
    from agrosim.scenario.checks import joint_speed_excess

    out = [str(x) for x in joint_speed_excess(plan.nominal, plan.scenario)]
    return out + plan.modes.warnings(choices.SAMPLE_PERIOD_S)


@contextlib.contextmanager
def _output(a: argparse.Namespace) -> Iterator[OutputFolder | None]:
    """The command's ``--out`` folder held for the run (checked, locked), or ``None``."""
    if getattr(a, "out", None) is None:
        yield None
        return
    from agrosim.outputs.files import output_folder

    with output_folder(a.out, a.force, command=" ".join(["agrosim", *a.argv])) as folder:
        yield folder


def cmd_simulate(a: argparse.Namespace) -> int:
    """Run one scenario on one engine, print the max errors, write the run's files."""
    s = scenario_from_args(a)
    settings = engine_settings(a)
    _check_max_steps(a, a.engine)
    with _output(a) as out:
        from agrosim.engines import get
        from agrosim.plan import build_plan

        plan = build_plan(s, a.model)
        engine = get(a.engine, **settings)
        step = engine.check(plan)  # type: ignore[attr-defined]  # refused here, before warnings
        _warn(plan_warnings(plan), a.strict)
        if step is not None and step.refined:
            print(f"agrosim: note: {step.note(a.engine)}", file=sys.stderr)
        r = engine.simulate(plan)
        how = engine.describe(step.timestep_s) if step is not None else engine.describe()  # type: ignore[call-arg]
        shaped = (
            f" ({plan.shaper.name} on the {s.shaper_pose} pose's modes, "
            f"+{plan.shaper.delay_s:.4f} s)"
            if plan.shaper is not None
            else ""
        )
        drive = f"damper {s.damper}" if s.drive is None else "two-inertia drive"
        print(
            f"variant {s.name} · engine {r.engine} ({how}) · {drive} · "
            f"{s.profile} · T = {r.duration_s:.4f} s + tail {s.tail_s:g} s"
            + (
                f" · compensation {s.compensation_label}{shaped}"
                if s.compensation_label != COMPENSATION.default
                else ""
            )
            + (f" · payload {s.payload_kg:g} kg" if s.payload_kg else "")
        )
        print(format_table(r.summary()))
        report = r.drive_report()
        if report is not None:
            print(plan.drive.describe())
            print(format_drive_report(report))
        if out is not None:
            from agrosim.outputs.files import write_run

            write_run(out.path, r)
            print(f"wrote {out.path / 'timeseries.csv'}, summary.json, errors.png")
    return 0


def cmd_validate(a: argparse.Namespace) -> int:
    """Run the Pinocchio audit and write the errata table."""
    with _output(a) as out:
        assert out is not None
        from agrosim.model import load_parameters
        from agrosim.outputs.errata import write_validation
        from agrosim.studies.audit import audit_report

        load_parameters(a.model)  # a broken model fails now, in one line
        report = audit_report(a.model)
        write_validation(out.path, report)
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
    print(f"wrote {out.path / 'pinocchio_check.json'}, pinocchio_check.md")
    return 0


@contextlib.contextmanager
def _progress(total: int, quiet: bool, **kw: Any) -> Iterator[Any]:
    """A tqdm bar that clears itself when the command stops on an error or a signal."""
    from tqdm import tqdm

    bar = tqdm(total=total, disable=quiet, **kw)
    try:
        yield bar
    except BaseException:
        bar.leave = False
        raise
    finally:
        bar.close()


def cmd_reproduce(a: argparse.Namespace) -> int:
    """Run the paper's study end to end and write the report."""
    drive = _drive(a)
    with _output(a) as out, contextlib.ExitStack() as stack:
        assert out is not None
        from agrosim.model import load_parameters
        from agrosim.scenario.budget import available_cores
        from agrosim.studies.beside import reproduction_parts

        load_parameters(a.model)  # a broken model fails now, in one line, before any stage
        beside = None
        if choices.REPRODUCTION_PROCESSES > 1 and available_cores() > 1:
            # started before the study's imports, so that the two processes import side by side
            beside = stack.enter_context(reproduction_parts(a.model, drive))
        from agrosim.outputs.document import Report
        from agrosim.outputs.reproduction_report import headline_table, write_reproduction
        from agrosim.studies.reproduction import STAGES, run_reproduction

        with _progress(len(STAGES) + 1, a.quiet, desc="reproduce", unit="stage") as bar:

            def stage(name: str) -> None:
                if bar.n or name != STAGES[0]:
                    bar.update()
                bar.set_postfix_str(name)

            compensation = a.compensation or choices.DEFAULT_COMPENSATION
            study = run_reproduction(a.model, compensation, stage, drive, beside=beside)
            bar.update()
            bar.set_postfix_str("writing the report")
            summary = write_reproduction(out.path, study)
            bar.update()
    rep = Report("")
    rep.table(*headline_table(summary["headline"]))
    print("\n".join(rep.markdown().splitlines()[2:]).strip())
    for c in summary["claims"]:
        print(f"- {c['claim']}: {c['verdict']}")
    tol = f"{100 * choices.REPRODUCTION_TOLERANCE:g} %"
    print(
        f"reproduced all three within {tol}: {'yes' if summary['any_within_tolerance'] else 'no'}"
    )
    print(f"took {summary['elapsed_s']:.1f} s; wrote {out.path / 'report.md'}, report.html")
    return 0


def grid_from_args(a: argparse.Namespace) -> Any:
    """The sweep's grid, from ``--grid`` or the flags, every value checked (no heavy import)."""
    from agrosim.studies.sweep import SweepGrid, load_grid

    if a.grid:
        grid = load_grid(a.grid)
        if getattr(a, "drive", None) is not None:
            raise AgrosimError(
                '--drive with --grid: name the drive in the grid file (drive = "NAME or FILE.toml")'
            )
        _check_applies(a, grid.compensation, grid.shaper)
        return grid
    if not a.vmax:
        raise AgrosimError("give --vmax V [V ...] (and --amax or --amax-ratio), or --grid")
    grid = SweepGrid(
        vmax_mps=tuple(a.vmax),
        amax_mps2=tuple(a.amax) if a.amax else None,
        amax_ratio=a.amax_ratio,
        stiffness_nm_per_rad=tuple(a.stiffness) if a.stiffness else (None,),
        damping_nms_per_rad=tuple(a.damping_coefficient) if a.damping_coefficient else (None,),
        damper=tuple(a.damper) if a.damper else (DAMPER.default,),
        payload_kg=tuple(a.payload) if a.payload else (0.0,),
        start_m=tuple(tuple(p) for p in a.start) if a.start else SweepGrid.start_m,
        end_m=tuple(tuple(p) for p in a.end) if a.end else SweepGrid.end_m,
        profile=a.profile or PROFILE.default,
        jmax_mps3=a.jmax,
        drive=_drive(a),
        branch=a.branch or BRANCH.default,
        initial=a.initial or INITIAL.default,
        tail_s=a.tail if a.tail is not None else choices.TAIL_S,
        engine=a.engine or ENGINE.default,
        compensation=tuple(a.compensation) if a.compensation else (COMPENSATION.default,),
        shaper=tuple(a.shaper) if a.shaper else (SHAPER.default,),
        shaper_pose=a.shaper_pose or SHAPER_POSE.default,
        controller_mass_scale=(
            a.controller_mass_scale if a.controller_mass_scale is not None else 1.0
        ),
        controller_stiffness_scale=(
            a.controller_stiffness_scale if a.controller_stiffness_scale is not None else 1.0
        ),
    )
    _check_applies(a, grid.compensation, grid.shaper)
    return grid


def cmd_sweep(a: argparse.Namespace) -> int:
    """Run a parameter grid and write results.csv and its plots."""
    from agrosim.studies.sweep import check_grid_size

    grid = grid_from_args(a)
    _check_max_steps(a, grid.engine)
    if a.engine and a.grid and a.engine != grid.engine:
        raise AgrosimError(f"--engine {a.engine} and the grid file's engine {grid.engine} differ")
    if a.threads is not None and (a.scheduler or grid.engine == "analytic"):
        where = "the Dask workers choose their own" if a.scheduler else "it runs on one thread"
        raise AgrosimError(
            f"--threads applies to mujoco and analytic-rk4 in this process ({where})"
        )
    n = check_grid_size(grid)
    heatmap = grid.check_heatmap(a.heatmap)
    grid.cases()  # every case's values, before any work
    with _output(a) as out:
        assert out is not None
        from agrosim.outputs.files import staged_output, write_results
        from agrosim.studies.sweep import prepare_sweep, run_sweep

        where = f"Dask at {a.scheduler}" if a.scheduler else "this process"
        swept = ", ".join(grid.swept) or "—"
        print(f"sweep: {_count(n, 'case')} on {grid.engine} in {where}; swept: {swept}")
        parts = prepare_sweep(grid, a.chunk_size, a.model)  # every check, before the bar
        with _progress(n, a.quiet, unit="case", desc="sweep") as bar:
            rows = run_sweep(
                grid, a.chunk_size, a.model, a.scheduler, a.threads, bar.update, a.strict, parts
            )
        from agrosim.outputs.plots import plot_sweep

        with staged_output(out.path) as tmp:
            write_results(tmp / "results.csv", rows)
            plots = plot_sweep(rows, grid, tmp, heatmap)
    failed = [r for r in rows if r["status"].startswith("failed")]
    warned = [r for r in rows if r["status"].startswith("warning")]
    good = [r for r in rows if not r["status"].startswith("failed")]
    if good:
        worst = max(good, key=lambda r: max(r[f"max_abs_error_{x}_m"] for x in "xyz"))
        print(
            f"largest error: case {worst['case']} (v_max {worst['vmax_mps']:g} m/s): "
            "max |Δp| = "
            + ", ".join(f"{1e3 * worst[f'max_abs_error_{x}_m']:.3f}" for x in "xyz")
            + " mm"
        )
    for label, these in (("failed", failed), ("with a warning", warned)):
        if these:
            ids = ", ".join(str(r["case"]) for r in these[:10]) + (", …" if len(these) > 10 else "")
            print(
                f"{_count(len(these), 'case')} {label} (cases {ids}; see the status column)",
                file=sys.stderr,
            )
    print(f"wrote {out.path / 'results.csv'}, " + ", ".join(plots))
    return 0


def _drive(a: argparse.Namespace) -> Any:
    """The ``--drive`` flag's drive (``None``: the paper's), read and checked (no heavy import).

    Raises:
        DriveError: the name is neither ``paper``, a preset nor a readable drive file.
        AgrosimError: ``--damper`` given with a two-inertia drive (it is the paper drive's).
    """
    if getattr(a, "drive", None) is None:
        return None
    from agrosim.scenario.files import resolve_drive

    drive = resolve_drive(a.drive)
    if drive is not None and getattr(a, "damper", None):
        raise AgrosimError(
            "--damper is the paper drive's reading; a two-inertia drive file gives its "
            "transmission and bearing damping"
        )
    return drive


def _paper_drive_only(s: Scenario, command: str) -> None:
    if s.drive is not None:
        raise AgrosimError(
            f"{command} shows the paper's drive; --drive applies to simulate, sweep, reproduce "
            "and cycle"
        )


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'s' if n != 1 else ''}"


def cmd_render(a: argparse.Namespace) -> int:
    """Simulate one scenario and write its video, GIF and key frames."""
    from agrosim.outputs.render import RenderSettings

    _check_max_steps(a, "mujoco")
    s = scenario_from_args(a)
    _paper_drive_only(s, "render")
    settings = RenderSettings(a.width, a.height, a.fps, a.magnify)
    from agrosim.outputs.gl import choose_backend

    # MuJoCo fixes its OpenGL backend when first imported, which has not happened yet.
    os.environ["MUJOCO_GL"] = choose_backend()
    with _output(a) as out:
        assert out is not None
        from agrosim.engines import get
        from agrosim.outputs.files import staged_output
        from agrosim.outputs.render import frame_count, memory_bytes, render_run
        from agrosim.plan import build_plan
        from agrosim.scenario import budget

        plan = build_plan(s, a.model)
        frames = frame_count(settings, plan.end_time_s)
        budget.check_memory(
            memory_bytes(settings, plan.end_time_s, choices.SAMPLE_PERIOD_S),
            f"a render of {_count(frames, 'frame')} at {settings.width}×{settings.height}",
        )
        engine = get("mujoco")
        engine.check(plan)  # type: ignore[attr-defined]
        _warn(plan_warnings(plan), False)
        r = engine.simulate(plan)
        with staged_output(out.path) as tmp:
            names = render_run(plan, r, tmp, settings)
    print(
        f"rendered variant {s.name}: {_count(frames, 'frame')} at {a.fps} fps, "
        f"{a.width}×{a.height}, deflection ×{a.magnify:g} (OpenGL: {os.environ['MUJOCO_GL']})"
    )
    print(f"wrote {out.path / names[0]}, " + ", ".join(names[1:]))
    return 0


def cmd_view(a: argparse.Namespace) -> int:
    """Play one scenario in MuJoCo's passive viewer."""
    from agrosim.outputs.view import check, check_display, view
    from agrosim.plan import build_plan

    _check_max_steps(a, "mujoco")
    s = scenario_from_args(a)
    check_display()
    _paper_drive_only(s, "view")
    plan = build_plan(s, a.model)
    check(plan)
    _warn(plan_warnings(plan), False)
    stats = view(plan, seconds=a.seconds, realtime=not a.fast, loop=a.loop)
    print(
        f"viewed variant {s.name}: T = {plan.duration_s:.3f} s + tail {s.tail_s:g} s; stepped "
        f"{_count(stats.steps, 'step')}, {_count(stats.frames, 'frame')}, "
        f"t = {stats.sim_time_s:.3f} s; viewer closed"
    )
    return 0


POSE_FLAGS = ("branch", "stiffness", "damping_coefficient", "damper", "payload")
"""The scenario flags that apply to ``modes --pose`` (the others describe a path)."""


def _format_vector(v: Any, digits: int = 6) -> str:
    return "(" + ", ".join(f"{x:.{digits}g}" for x in v) + ")"


def _per_joint(v: Any) -> str:
    """One value if every joint has it, else the three."""
    return f"{v[0]:g}" if len(set(v)) == 1 else _format_vector(v)


def cmd_modes(a: argparse.Namespace) -> int:
    """Print the arm's linearised modes at a pose or along a path; write JSON and the map."""
    if getattr(a, "drive", None) is not None:
        raise AgrosimError(
            "modes shows the paper drive's modes; a two-inertia drive's are "
            "agrosim.physics.modes.two_inertia_modes (--drive applies to simulate, sweep, "
            "reproduce and cycle)"
        )
    if a.pose is not None:  # every argument checked before any heavy import
        extra = [
            f"--{k.replace('_', '-')}"
            for k in FLAG_FIELDS
            if k not in POSE_FLAGS and getattr(a, k, None) is not None
        ] + [f"--{k}" for k in ("variant", "scenario") if getattr(a, k) is not None]
        if a.samples is not None:
            extra.append("--samples")
        if extra:
            raise AgrosimError(
                f"{', '.join(extra)} {'describes' if len(extra) == 1 else 'describe'} a path; "
                "with --pose give only " + ", ".join(f"--{k.replace('_', '-')}" for k in POSE_FLAGS)
            )
    else:
        moot = [
            f"--{k.replace('_', '-')}"
            for k in MODES_MOOT_FLAGS
            if getattr(a, k, None) not in (None, False)
        ]
        if moot:
            raise AgrosimError(
                f"{', '.join(moot)} {'changes' if len(moot) == 1 else 'change'} how the arm is "
                "driven along the path, not its "
                "modes at rest there; leave them out of modes --path"
            )
        scenario_from_args(a)
    _check_max_steps(a, None)
    with _output(a) as out:
        return _modes(a, out)


MODES_MOOT_FLAGS = (
    "compensation",
    "shaper",
    "shaper_pose",
    "tail",
    "initial",
    "feedback_gain",
    "controller_mass_scale",
    "controller_stiffness_scale",
)
"""Scenario flags that do not change the modes along a path (the arm linearised at rest)."""


def _check_max_steps(a: argparse.Namespace, engine: str | None) -> None:
    """Refuse ``--max-steps`` where no adaptive engine runs (``engine``: the run's, or none)."""
    if getattr(a, "max_steps", None) is not None and engine != "analytic":
        runs = f"runs {engine}" if engine else "runs no engine"
        raise AgrosimError(
            f"--max-steps limits the adaptive engine (--engine analytic); this {a.command} {runs}"
        )


def _modes(a: argparse.Namespace, out: OutputFolder | None) -> int:
    import numpy as np

    from agrosim.model import load_parameters
    from agrosim.outputs.files import write_modes
    from agrosim.physics.kinematics import forward, inverse
    from agrosim.physics.modes import paper_drive_matrices, quadratic_modes, shape_summary
    from agrosim.plan import build_plan
    from agrosim.scenario import Scenario
    from agrosim.studies.linearisation import arm_model, euler_inverse_eigenvalues, relative_gaps
    from agrosim.studies.modal_map import mode_rows, modes_along, path_summary, workspace_map

    if a.pose is not None:
        nominal = load_parameters(a.model)
        s = Scenario(
            **{FLAG_FIELDS[k]: getattr(a, k) for k in POSE_FLAGS if getattr(a, k, None) is not None}
        )
        arm = nominal.with_payload(s.payload_kg) if s.payload_kg else nominal
        k, c = s.drive_parameters(nominal)
        p = np.asarray(a.pose, dtype=float)
        q_cmd = inverse(arm, p, s.branch)
        q_eq, M, C, K = paper_drive_matrices(arm, q_cmd, k, c, s.damper)
        modes = quadratic_modes(M, C, K)
        print(
            f"modes at rest at P = {_format_vector(p)} m · branch {s.branch} · k = "
            f"{_per_joint(k)} N·m/rad, c = {_per_joint(c)} N·m·s/rad"
            + (f" · payload {s.payload_kg:g} kg" if s.payload_kg else "")
        )
        sag = forward(arm, q_eq) - p
        print(f"θ_cmd = {_format_vector(q_cmd)} rad held; at rest θ* = {_format_vector(q_eq)} rad")
        print(
            f"static sag of P = {_format_vector(1e3 * sag, 4)} mm (damper {s.damper}: both "
            "readings linearise alike at rest)"
        )
        print(f"{'mode':>4} {'f_n [Hz]':>10} {'f_d [Hz]':>10} {'ζ':>7} {'σ [1/s]':>9}  shape")
        for i, m in enumerate(modes, 1):
            f_d = f"{m.f_d_hz:10.4f}" if not m.overdamped else f"{'overdamped':>10}"
            print(
                f"{i:>4} {m.f_n_hz:10.4f} {f_d} {m.zeta:7.4f} {m.decay_per_s:9.3f}  "
                f"{shape_summary(m)}"
            )
        cannot_rest = bool(np.linalg.eigvalsh(0.5 * (K + K.T)).min() <= 0)
        if cannot_rest:
            gap = None
            print(
                f"agrosim: warning: the arm has no stable rest at P = {_format_vector(p)} m: "
                "the drives are softer than gravity's pull (K = diag(k) + ∂G/∂q is not positive "
                "definite), so these are the modes of an arm falling away from θ*",
                file=sys.stderr,
            )
            print("MuJoCo check skipped: there is no rest to linearise about")
        elif s.payload_kg:
            gap = None
            print("MuJoCo check skipped: the payload is merged into the analytic arm only here")
        else:
            lam = euler_inverse_eigenvalues(arm_model(k, c, s.damper, a.model), q_cmd)
            gap = float(relative_gaps(lam, [m.eigenvalue for m in modes]).max())
            print(
                f"MuJoCo's mjd_transitionFD (Euler step inverted) agrees to {gap:.1e} (largest "
                "relative eigenvalue gap)"
            )
        data: dict[str, Any] = {
            "pose_m": p.tolist(),
            "branch": s.branch,
            "stiffness_nm_per_rad": k.tolist(),
            "damping_nms_per_rad": c.tolist(),
            "payload_kg": s.payload_kg,
            "q_cmd_rad": q_cmd.tolist(),
            "q_eq_rad": q_eq.tolist(),
            "modes": mode_rows(modes),
            "mujoco_fd_max_relative_gap": gap,
        }
        theta1, trace = float(q_cmd[0]), np.array([[np.hypot(p[0], p[1]), p[2]]])
    else:
        s = scenario_from_args(a)
        plan = build_plan(s, a.model)
        arm, k, c = plan.arm, plan.stiffness_nm_per_rad, plan.damping_nms_per_rad
        pm = modes_along(plan.reference, arm, k, c, a.samples or choices.MODES_ALONG_SAMPLES)
        tab = pm.table
        print(
            f"modes along variant {s.name}'s path at {pm.t_s.size} held poses (T = "
            f"{plan.duration_s:.4f} s) · branch {s.branch} · k = {_per_joint(k)} N·m/rad, "
            f"c = {_per_joint(c)} N·m·s/rad"
        )
        print("f_n [Hz] (ζ) of each mode, lowest first; * the joint-1 swing")
        for i, t in enumerate(pm.t_s):
            cells = [
                f"{f:8.4f} ({z:.3f}){'*' if sw else ' '}"
                for f, z, sw in zip(tab.f_n_hz[i], tab.zeta[i], tab.azimuthal[i], strict=True)
                if np.isfinite(f)
            ]
            line = f"t = {t:7.4f} s  P = {_format_vector(pm.p_m[i], 4):26s}" + " ".join(cells)
            print(line.rstrip())
        low = tab.f_n_hz[:, 0]
        print(f"lowest mode along the path: {np.nanmin(low):.4f} … {np.nanmax(low):.4f} Hz")
        if plan.shaper is not None:
            sh = plan.shaper
            print(
                f"shaper {sh.name} designed on the {s.shaper_pose} pose's modes: A = "
                f"{_format_vector(sh.amplitudes, 5)}, t = {_format_vector(sh.times_s, 5)} s, "
                f"delay {sh.delay_s:.4f} s"
            )
        data = {
            "scenario": s.to_dict(plan.nominal),
            "duration_s": plan.duration_s,
            "path": path_summary(pm),
        }
        theta1 = float(tab.q_cmd[-1, 0])
        trace = np.stack([np.hypot(pm.p_m[:, 0], pm.p_m[:, 1]), pm.p_m[:, 2]], axis=1)
    if out is not None:
        wmap = workspace_map(arm, k, c, theta1, s.branch)
        write_modes(out.path, data, wmap, trace)
        low = wmap.lowest_f_n_hz
        print(
            f"workspace map: lowest mode {np.nanmin(low):.3f} … {np.nanmax(low):.3f} Hz over "
            f"{int(np.isfinite(low).sum())} poses of a vertical half-plane through the base axis"
        )
        print(f"wrote {out.path / 'modes.json'}, workspace_map.png")
    return 0


def cmd_cycle(a: argparse.Namespace) -> int:
    """Plan a pick cycle with both planners, check both on MuJoCo and the analytic model."""
    from agrosim.scenario.task import load_task

    task = load_task(a.task)
    a.drive_model = _drive(a)  # read and checked before any heavy import
    if a.render and a.drive_model is not None:
        raise AgrosimError(
            "--render shows the paper's drive; drop --render to plan a cycle on a two-inertia drive"
        )
    render = None
    given = [f"--{k}" for k in ("magnify", "width", "height", "fps") if getattr(a, k) is not None]
    if given and not a.render:
        verb = "applies" if len(given) == 1 else "apply"
        raise AgrosimError(f"{', '.join(given)} {verb} to --render; add --render or drop them")
    if a.render:
        from agrosim.outputs.render import RenderSettings

        defaults = RenderSettings()
        render = RenderSettings(
            *(
                getattr(a, k) if getattr(a, k) is not None else getattr(defaults, k)
                for k in ("width", "height", "fps", "magnify")
            )
        )
        from agrosim.outputs.gl import choose_backend

        # MuJoCo fixes its OpenGL backend when first imported, which has not happened yet.
        os.environ["MUJOCO_GL"] = choose_backend()
    from agrosim.errors import WorkspaceError
    from agrosim.model import load_parameters
    from agrosim.model.files import resolve

    try:  # every point and line against the arm now, naming the file
        task.check(load_parameters(resolve(a.model)))
    except WorkspaceError as exc:
        raise WorkspaceError(f"task file {a.task!r}: {exc}") from None
    with _output(a) as out:
        assert out is not None
        return _cycle(a, task, render, out.path)


def _cycle(a: argparse.Namespace, task: Any, render: Any, out: Path) -> int:
    from tqdm import tqdm

    from agrosim.outputs.cycle_report import write_cycle
    from agrosim.scenario import Scenario
    from agrosim.studies.cycle import CHECK_ENGINES, run_cycle
    from agrosim.studies.cycle_agrosim import AgrosimOptions

    options = AgrosimOptions(
        shaper=a.shaper or choices.DEFAULT_SHAPER,
        line_entry=not a.no_line_entry,
        blend_home=not a.no_blend,
    )
    drive = Scenario(
        **({"damper": a.damper} if a.damper else {}),
        **({"drive": a.drive_model} if a.drive_model is not None else {}),
    )
    stages = 3 + 2 * len(CHECK_ENGINES) + 1
    with tqdm(total=stages, desc="cycle", disable=a.quiet, unit="stage") as bar:
        current = ["checking the task"]

        def stage(name: str) -> None:
            if bar.n or name != current[0]:
                bar.update()
            current[0] = name
            bar.set_postfix_str(name)

        def progress(what: str) -> None:
            bar.set_postfix_str(f"{current[0]}: {what}")

        study = run_cycle(task, drive, a.model, options, stage, progress)
        stage("writing the files")
        summary, names = write_cycle(out, study, render)
        bar.update()
    print(format_cycle(summary))
    print(f"took {summary['elapsed_s']:.1f} s; wrote {out / names[0]}, " + ", ".join(names[1:]))
    return 0


def format_cycle(s: dict[str, Any]) -> str:
    """What ``agrosim cycle`` prints: both cycle times, the ratio, every fruit, the checks."""
    t = s["task"]
    lim = t["limits"]
    n = len(t["fruits_m"])
    lines = [
        f"pick cycle · {n} fruit{'s' if n != 1 else ''} · tolerance "
        f"{1e3 * t['tolerance_m']:g} mm · dwell {t['dwell_s']:g} s · approach line "
        f"{t['approach_m']:g} m · branch {t['branch']}",
        "joint limits: speed "
        + _format_vector(lim["joint_speed_rad_per_s"], 4)
        + " rad/s, acceleration "
        + _format_vector(lim["joint_acceleration_rad_per_s2"], 4)
        + " rad/s², jerk "
        + _format_vector(lim["joint_jerk_rad_per_s3"], 4)
        + " rad/s³"
        + (f" (defaults: {s['limits_default_from']})" if t["default_limits"] else ""),
    ]
    if "describe" in s["drive"]:  # a two-inertia drive (the paper's is the default)
        lines.append(s["drive"]["describe"])
    for name in ("agrosim", "baseline"):
        p = s[name]
        lines.append(
            f"{name:<8s} ({p['compensation']} command): cycle {p['cycle_time_s']:.3f} s, "
            f"{p['time_per_fruit_s']:.3f} s per fruit"
        )
    lines.append(
        f"agrosim's cycle is {100 * s['shorter_than_baseline']:.1f} % shorter than the baseline's"
    )
    lines.append(
        "planned in "
        + ", ".join(
            f"{s[n]['planning_time_s']:.2f} s ({s[n]['planning_time_per_fruit_s']:.3f} s per "
            f"fruit) by {n}"
            for n in ("agrosim", "baseline")
        )
    )
    lines.append(
        f"{'per fruit [s]':18s}{'move':>7s}{'settle':>8s}{'dwell':>8s}{'return':>8s}"
        "   max ‖Δp‖ [µm] in the dwell, on the approach line (MuJoCo / analytic)"
    )

    def um(e: dict[str, float] | None) -> str:
        if e is None:
            return "—"
        floor = choices.CYCLE_PRINT_FLOOR_M
        return " / ".join(
            f"<{1e6 * floor:g}" if e[k] < floor else f"{1e6 * e[k]:.4g}"
            for k in ("mujoco", "analytic")
        )

    for name in ("agrosim", "baseline"):
        for f in s["fruits"]:
            r = f if name == "agrosim" else f["baseline"]
            lines.append(
                f"{name:<9s}fruit {f['fruit']:<3d}{r['move_time_s']:7.3f}{r['settle_time_s']:8.3f}"
                f"{r['dwell_s']:8.3f}{r['return_time_s']:8.3f}   {um(r['max_error_dwell_m'])}, "
                f"{um(r['max_error_approach_m'])}"
            )
    for name in ("agrosim", "baseline"):
        p = s[name]
        met = ", ".join(f"{e} {'yes' if ok else 'NO'}" for e, ok in p["tolerance_met"].items())
        lines.append(
            f"{name}: every dwell and approach line within tolerance — {met}; engines agree: "
            f"{'yes' if p['engines_agree'] else 'NO'} (largest gap "
            f"{1e6 * p['largest_engine_gap_m']:.3g} µm)"
        )
    return "\n".join(lines)


def format_table(summary: dict[str, Any]) -> str:
    """The short table of max errors that ``simulate`` prints, in [mm]."""
    import numpy as np

    rows = [
        ("max |Δp| during motion", summary["max_abs_error_motion_m"]),
        ("max |Δp| with tail", summary["max_abs_error_all_m"]),
        ("Δp at the end", summary["final_error_m"]),
    ]
    cells = [[f"{1e3 * x:.4f}" for x in np.asarray(v)] for _, v in rows]
    width = max(10, *(len(c) + 2 for row in cells for c in row))
    lines = [f"{'':24s}" + "".join(f"{h:>{width}s}" for h in ("x [mm]", "y [mm]", "z [mm]"))]
    for (label, _), row in zip(rows, cells, strict=True):
        lines.append(f"{label:24s}" + "".join(f"{c:>{width}s}" for c in row))
    return "\n".join(lines)


def format_drive_report(report: dict[str, Any]) -> str:
    """The per-joint drive report that ``simulate`` prints (over the motion 0 ≤ t ≤ T)."""
    rows = [
        ("peak |τ_m| [N·m]", report["peak_motor_torque_nm"], "{:.2f}"),
        ("torque limit [N·m]", report["torque_limit_nm"], "{:.6g}"),
        ("clip active [% of motion]", [100 * x for x in report["saturated_fraction"]], "{:.2f}"),
        ("peak motor speed [rad/s]", report["peak_motor_speed_radps"], "{:.3f}"),
        ("speed limit [rad/s]", report["speed_limit_rad_per_s"], "{:.4g}"),
        ("speed limit exceeded", report["speed_limit_exceeded"], "{}"),
    ]
    cells = [[fmt.format(x) for x in v] for _, v, fmt in rows]
    width = max(10, *(len(c) + 2 for row in cells for c in row))
    head = "".join(f"{h:>{width}s}" for h in ("joint 1", "joint 2", "joint 3"))
    lines = [f"{'drive, 0 ≤ t ≤ T':27s}" + head]
    for (label, _, _), row in zip(rows, cells, strict=True):
        lines.append(f"{label:27s}" + "".join(f"{c:>{width}s}" for c in row))
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``agrosim`` and its subcommands."""
    parser = _Parser(prog="agrosim", description="Simulate the paper's compliant RRR agro-robot.")
    parser.add_argument("--version", action="version", version=f"agrosim {__version__}")
    parser.add_argument(
        "--model", type=_text("--model"), help="MJCF model of the arm (default: the shipped one)"
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("simulate", help="simulate one scenario on one engine")
    _scenario_args(p)
    p.add_argument("--engine", choices=ENGINE.values, default=ENGINE.default, help=ENGINE.help)
    p.add_argument(
        "--integrator",
        choices=INTEGRATOR.values,
        help=f"MuJoCo integrator (default {INTEGRATOR.default})",
    )
    p.add_argument(
        "--timestep",
        type=float,
        help=f"fixed step [s], checked against the arm's fastest mode (default "
        f"{choices.MUJOCO_TIMESTEP_S:g} for mujoco, {choices.RK4_TIMESTEP_S:g} for analytic-rk4, "
        "refined when the arm needs it)",
    )
    p.add_argument(
        "--equations",
        choices=EQUATIONS.values,
        help=f"analytic engines: {EQUATIONS.help} (default {EQUATIONS.default})",
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="fail, instead of warning, on a joint above 2π rad/s or on numbers the model "
        "cannot vouch for (a sagging or unstable arm, a mode faster than the samples)",
    )
    _common_args(p, "write timeseries.csv, summary.json, errors.png", out_required=False)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("sweep", help="run a grid of cases fast (rollout or batched engine)")
    g = p.add_argument_group("grid (or --grid FILE.toml with the same names)")
    g.add_argument("--grid", metavar="FILE.toml", type=_text("--grid"), help="grid file")
    g.add_argument("--vmax", type=float, nargs="+", help="max speeds of P [m/s]")
    amax = g.add_mutually_exclusive_group()
    amax.add_argument("--amax", type=float, nargs="+", help="max accelerations [m/s²]")
    amax.add_argument("--amax-ratio", type=float, help="a_max = R·v_max [1/s]")
    g.add_argument("--stiffness", type=float, nargs="+", help="drive stiffness k [N·m/rad]")
    g.add_argument(
        "--damping-coefficient", type=float, nargs="+", help="drive damping c [N·m·s/rad]"
    )
    _choice_flag(g, DAMPER, many=True)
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
    _choice_flag(g, PROFILE)
    g.add_argument("--jmax", type=float, help="max jerk of P [m/s³] (scurve, smooth-jerk)")
    _drive_flag(g)
    _choice_flag(g, BRANCH)
    _choice_flag(g, INITIAL)
    g.add_argument("--tail", type=float, help=f"settling time [s] (default {choices.TAIL_S})")
    _control_args(g, many=True)
    p.add_argument("--engine", choices=ENGINE.values, help=f"{ENGINE.help} (default mujoco)")
    p.add_argument("--chunk-size", type=_whole("--chunk-size"), help="cases per batched call (≥ 1)")
    p.add_argument(
        "--threads",
        type=_threads,
        help="threads in this process: rollout (mujoco) or numba (analytic-rk4); default one "
        "per core",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        type=_scheduler,
        help="Dask scheduler, e.g. tcp://host:8786",
    )
    p.add_argument(
        "--heatmap", nargs=2, metavar=("P1", "P2"), help="two swept parameters of the heat map"
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="stop at a case that goes unstable, or whose numbers the model cannot vouch for "
        "(a sagging arm, one that cannot rest, a mode faster than the samples; default: its row "
        "says so)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _common_args(p, "write results.csv and plots")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("render", help="headless video of a run (MP4, GIF, key frames)")
    _scenario_args(p)
    p.add_argument("--magnify", type=float, default=1.0, help="draw the deflection ×N")
    p.add_argument("--width", type=int, default=960, help="frame width [px] (even)")
    p.add_argument("--height", type=int, default=540, help="frame height [px] (even)")
    p.add_argument("--fps", type=int, default=30, help="frames per simulated second")
    _common_args(p, "write render.mp4, .gif, PNGs")
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("view", help="play a run in MuJoCo's passive viewer (needs a display)")
    _scenario_args(p)
    p.add_argument("--seconds", type=_seconds, help="close after this much wall time [s]")
    p.add_argument("--loop", action="store_true", help="replay the run until closed")
    p.add_argument("--fast", action="store_true", help="as fast as possible, not real time")
    _common_args(p, None)
    p.set_defaults(func=cmd_view)

    p = sub.add_parser("reproduce", help="the paper's study end to end, with its report")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    _compensation_flag(p)
    _drive_flag(p)
    _common_args(p, "write report.md, report.html")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("modes", help="the arm's linearised vibration modes at a pose or on a path")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument(
        "--pose", nargs=3, type=float, metavar=("X", "Y", "Z"), help="P held at rest here [m]"
    )
    where.add_argument(
        "--path",
        action="store_true",
        help="along the scenario's path (give --variant, --scenario or flags)",
    )
    _scenario_args(p)
    p.add_argument(
        "--samples",
        type=_pose_count,
        help=f"poses along the path (default {choices.MODES_ALONG_SAMPLES})",
    )
    _common_args(p, "write modes.json and workspace_map.png", out_required=False)
    p.set_defaults(func=cmd_modes)

    p = sub.add_parser(
        "cycle", help="pick cycle: agrosim's compliance-aware plan against a time-optimal baseline"
    )
    p.add_argument(
        "--task",
        metavar="FILE.toml",
        type=_text("--task"),
        required=True,
        help="task file ([task], [limits])",
    )
    _choice_flag(p, DAMPER)
    _drive_flag(p)
    p.add_argument(
        "--shaper",
        choices=choices.shaper_kinds(),
        help="agrosim: input-shape every motion from rest to rest instead of entering lines at "
        "speed and passing home (default: no shaping)",
    )
    p.add_argument(
        "--no-line-entry", action="store_true", help="agrosim: enter approach lines from rest"
    )
    p.add_argument("--no-blend", action="store_true", help="agrosim: stop at home each time")
    p.add_argument("--render", action="store_true", help="also render agrosim's cycle (MP4, GIF)")
    p.add_argument("--magnify", type=float, help="render: draw the deflection ×N (default 1)")
    p.add_argument("--width", type=int, help="render: frame width [px] (even; default 960)")
    p.add_argument("--height", type=int, help="render: frame height [px] (even; default 540)")
    p.add_argument("--fps", type=int, help="render: frames per simulated second (default 30)")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    _common_args(p, "write cycle.json, timeseries.csv, cycle_errors.png")
    p.set_defaults(func=cmd_cycle)

    p = sub.add_parser("validate", help="audit the paper's equations with Pinocchio")
    _common_args(p, "write pinocchio_check.json and pinocchio_check.md")
    p.set_defaults(func=cmd_validate)
    return parser


def _check_mujoco_gl() -> None:
    """A ``MUJOCO_GL`` that importing MuJoCo would refuse, as one line before any import."""
    given = os.environ.get("MUJOCO_GL", "")
    value = given.lower().strip()
    if value and value not in (*choices.MUJOCO_GL_VALUES, *choices.MUJOCO_GL_OFF):
        raise AgrosimError(
            f"MUJOCO_GL = {given!r} is not a value MuJoCo accepts; unset it, or set one of "
            f"{', '.join(choices.MUJOCO_GL_VALUES[:3])} (or {choices.MUJOCO_GL_OFF[0]} where "
            "nothing renders)"
        )


def _advice(exc: LimitError, a: argparse.Namespace) -> str:
    """What to change, in this command's flags, for a run refused by a limit."""
    if exc.setting == "timestep":
        if not hasattr(a, "timestep"):  # reproduce: its studies run at steps of their own
            what = "the drive file (--drive)" if getattr(a, "drive", None) else "the model"
            return (
                f"{a.command} runs its studies at fixed steps; change {what} so that its fastest "
                "mode allows them, or study it with simulate or sweep, which choose their step"
            )
        step = f" {exc.value:.6g}" if exc.value else ""
        return f"give --timestep{step} or less, or leave --timestep out to let the engine choose"
    if exc.setting == "adaptive_steps":
        need = f" {math.ceil(exc.value):d}" if exc.value else ""
        other = (
            "use --engine analytic-rk4 or mujoco (fixed steps chosen for the fastest mode), or "
            if a.command in ("simulate", "sweep")
            else ""
        )
        return f"{other}raise --max-steps (to{need} or more) or ${choices.MAX_ADAPTIVE_STEPS_ENV}"
    from agrosim.scenario.budget import format_bytes

    need = f" {format_bytes(1.25 * exc.value).replace(' ', '')}" if exc.value else ""
    if a.command == "cycle":
        return (
            "make the task's motions shorter (dwell_s, fewer fruits) or its [limits] less "
            f"tight, or raise --max-memory (e.g. --max-memory{need})"
        )
    text = str(exc)
    one_case = "chunk of 1 case " in text
    chunk = "use a smaller --chunk-size, " if "chunk" in text and not one_case else ""
    step = "a larger --timestep, " if getattr(a, "timestep", None) else ""
    if not hasattr(a, "tail"):  # reproduce: the study's runs are its own
        shorter = ""
    elif a.command != "sweep" or one_case:
        shorter = "make the run shorter (--tail, --vmax, --amax), "
    else:
        shorter = "sweep fewer values, " if "a sweep of" in text else ""
    first = f"{chunk}{step}{shorter}"
    return f"{first}{'or r' if first else 'r'}aise --max-memory (e.g. --max-memory{need})"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``agrosim``; returns the exit code."""
    if threading.current_thread() is not threading.main_thread():
        return _main(argv)
    previous = {s: signal.signal(s, _on_signal) for s in SIGNALS}
    try:
        return _main(argv)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _main(argv: Sequence[str] | None) -> int:
    global _stopping
    _stopping = None
    a: argparse.Namespace | None = None
    try:
        a = build_parser().parse_args(argv)
        a.argv = list(sys.argv[1:] if argv is None else argv)
        if not hasattr(a, "model"):
            a.model = None
        from agrosim.model.files import resolve
        from agrosim.scenario import budget

        resolve(a.model)  # a missing model fails now, before any work
        out = getattr(a, "out", None)
        a.out_existed = bool(out and out.strip() and Path(out).exists())
        budget.current()  # a bad $AGROSIM_MAX_MEMORY or $AGROSIM_MAX_STEPS too
        _check_mujoco_gl()
        with budget.limits(a.max_memory, a.max_steps):
            return int(a.func(a))
    except LimitError as exc:
        assert a is not None
        print(f"agrosim: error: {exc}; {_advice(exc, a)}", file=sys.stderr)
        return EXIT_USAGE
    except AgrosimError as exc:
        print(f"agrosim: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except (Interrupted, KeyboardInterrupt) as exc:
        signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
        out = getattr(a, "out", None)
        kept = ""
        if out:
            existed = getattr(a, "out_existed", True)
            kept = f"; {out!r} holds what it held before" if existed else "; nothing was written"
        print(f"agrosim: interrupted by {signal.Signals(signum).name}{kept}", file=sys.stderr)
        return _exit_now(128 + signum)
    except BrokenPipeError:  # the reader went away (``agrosim ... | head``): nothing to say
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except MemoryError:
        print(
            "agrosim: error: out of memory; lower --max-memory so that the run is refused "
            "before it starts, or free memory",
            file=sys.stderr,
        )
        return EXIT_USAGE
    except OSError as exc:  # a file agrosim reads or writes outside the checked paths
        where = f": {exc.filename}" if exc.filename else ""
        print(f"agrosim: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return EXIT_USAGE
    except Exception as exc:  # a bug: one line, the traceback on request
        if os.environ.get("AGROSIM_TRACEBACK"):
            import traceback

            traceback.print_exc()
        print(
            f"agrosim: internal error: {type(exc).__name__}: {' '.join(str(exc).split())[:300]} "
            "(a bug in agrosim; set AGROSIM_TRACEBACK=1 for the traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


def _exit_now(code: int) -> int:
    """``code``, or, if an engine's worker thread still runs, the process's end at once."""
    base = sys.modules.get("agrosim.engines.base")
    if (
        base is not None and base.worker_running()
    ):  # compiled code in another thread: it cannot be stopped, only ended
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


if __name__ == "__main__":
    sys.exit(main())

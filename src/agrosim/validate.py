"""``agrosim validate``: the Pinocchio audit written as the paper's errata table.

Writes ``pinocchio_check.json`` (every number) and ``pinocchio_check.md`` (readable), and measures
the consequence of the printed equations: the three Table 1 variants simulated with eqs (1)–(3)
as printed and as corrected.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from agrosim.audit import run_audit
from agrosim.engines import simulate_analytic
from agrosim.model import load_mujoco, load_parameters, model_path
from agrosim.output import staged_output, write_json
from agrosim.pinocchio_model import load_pinocchio
from agrosim.scenario import TABLE1_VARIANTS, variant


def consequence(path: str | Path | None = None) -> list[dict[str, Any]]:
    """Max |Δp| with printed vs corrected eqs (1)–(3) and their largest gap, per variant."""
    rows = []
    for name in TABLE1_VARIANTS:
        s = variant(name)
        fixed = simulate_analytic(s, path, equations="derived")
        printed = simulate_analytic(s, path, equations="printed")
        T = s.duration_s
        rows.append(
            {
                "variant": name,
                "max_abs_error_motion_corrected_m": fixed.max_abs_error_m(T).tolist(),
                "max_abs_error_motion_printed_m": printed.max_abs_error_m(T).tolist(),
                "max_pointwise_gap_m": np.abs(printed.error - fixed.error).max(axis=0).tolist(),
            }
        )
    return rows


def build_report(path: str | Path | None = None) -> dict[str, Any]:
    """Audit and consequence as one JSON-ready dictionary."""
    import mujoco
    import pinocchio

    report = run_audit(load_parameters(path), load_pinocchio(path), load_mujoco(path))
    file = Path(path or model_path()).resolve()
    try:
        report["model_file"] = str(file.relative_to(Path.cwd()))
    except ValueError:
        report["model_file"] = str(file)
    report["versions"] = {"pinocchio": pinocchio.__version__, "mujoco": mujoco.__version__}
    report["consequence"] = consequence(path)
    return report


def _g(x: float | None) -> str:
    return "—" if x is None else f"{x:.2e}"


def render_markdown(report: dict[str, Any]) -> str:
    """The readable errata table."""
    lines = [
        "# Pinocchio audit of the paper's model",
        "",
        f"Judge: Pinocchio {report['versions']['pinocchio']} on `{report['model_file']}`; an item"
        f" agrees when its error relative to the reference's largest magnitude is at most"
        f" {report['tolerance_rel']:g}. Samples: {report['samples']['random']} seeded random"
        f" states and {report['samples']['along_table1_paths']} along the Table 1 paths; IK items"
        f" on random reachable points. Note: {report['axial_inertia_note']}.",
        "",
        "## Errata",
        "",
        "| item | status | max abs error | max rel error | printed | corrected | corrected rel"
        " error | note |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for it in report["items"]:
        lines.append(
            f"| `{it['id']}` | **{it['status']}** | {_g(it['max_abs_error'])} {it['unit']} |"
            f" {_g(it['max_rel_error'])} | {it['printed']} | {it['corrected'] or '—'} |"
            f" {_g(it['corrected_max_rel_error'])} | {it['note']} |"
        )
    lines += [
        "",
        "## Three engines, one model file",
        "",
        "| pair | max abs | max rel |",
        "|---|---|---|",
    ]
    for name, v in report["three_way"]["pairs"].items():
        lines.append(f"| {name} | {v['max_abs']:.2e} | {v['max_rel']:.2e} |")
    lines += [
        "",
        "## Consequence of the printed equations (1)–(3)",
        "",
        "Analytic engine, default scenario settings; max |Δp| during the motion [mm].",
        "",
        "| variant | corrected x, y, z | printed x, y, z | largest pointwise gap x, y, z |",
        "|---|---|---|---|",
    ]
    for r in report["consequence"]:

        def mm(v: list[float]) -> str:
            return ", ".join(f"{1e3 * x:.3f}" for x in v)

        lines.append(
            f"| {r['variant']} | {mm(r['max_abs_error_motion_corrected_m'])} |"
            f" {mm(r['max_abs_error_motion_printed_m'])} |"
            f" {mm(r['max_pointwise_gap_m'])} |"
        )
    return "\n".join(lines) + "\n"


def write_validation(out: str | Path, path: str | Path | None = None) -> dict[str, Any]:
    """Run the audit; write ``pinocchio_check.json`` and ``pinocchio_check.md`` into ``out``."""
    report = build_report(path)
    with staged_output(out) as tmp:
        write_json(tmp / "pinocchio_check.json", report)
        (tmp / "pinocchio_check.md").write_text(render_markdown(report))
    return report

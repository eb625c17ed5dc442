"""Real drives: what the two-inertia drive changes, and the paper's drive as its limit.

* :func:`limit_study` — the gap between the two-inertia drive and the paper's ideal one along
  the schedule K_p = s·K_p0, B = B0/s (:func:`~agrosim.physics.two_inertia.paper_limit_drive`): it
  must shrink as the motor loop stiffens, like the series compliance 1/K_p;
* :func:`drive_report` — the per-joint drive report (peak torque, clipped fraction, peak motor
  speed against the limits) of a drive on Table 1's variants;
* :func:`feedforward_under_saturation` — the nominal feedforward with the drive's limit and
  with a limit that clips;
* :func:`numerics` — the batched engine's own error on a table of remedy figures, estimated by
  halving its step: what of each figure is numerics rather than physics.

All run on the batched engine (:mod:`agrosim.engines.rk4`), verified against the adaptive engine
and MuJoCo in the tests.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from agrosim import choices
from agrosim.choices import DAMPER, LIMIT_SCALES, DamperReading
from agrosim.engines import get
from agrosim.model import load_parameters
from agrosim.physics.two_inertia import TwoInertiaDrive, paper_limit_drive
from agrosim.plan import build_plan
from agrosim.scenario import TABLE1_VARIANTS, variant
from agrosim.scenario.files import resolve_drive

ENGINE = "analytic-rk4"
"""The engine of these studies."""
SATURATING_TORQUE_LIMIT_NM = (200.0, 250.0, 60.0)
"""A torque limit that clips on variant III (the preset's unclipped peaks are 320 / 320 / 96 N·m)
and still holds the arm at rest (static needs ≤ 70.4 / 16.7 N·m at joints 2 / 3)."""


def preset(name: str = choices.REAL_DRIVE_PRESET) -> TwoInertiaDrive:
    """A shipped drive preset (:data:`agrosim.choices.DRIVE_PRESETS`)."""
    drive = resolve_drive(name)
    assert drive is not None
    return drive


LIMIT_TAIL_S = 0.1
"""Tail of the limit study's runs [s]: the gap is largest during the motion."""


def limit_study(
    readings: tuple[DamperReading, ...] = DAMPER.values,  # type: ignore[assignment]
    scales: tuple[float, ...] = LIMIT_SCALES,
    variant_name: str = "III",
    model: str | Path | None = None,
    base: TwoInertiaDrive | None = None,
) -> list[dict[str, Any]]:
    """max_t |Δp_two-inertia(t) − Δp_paper(t)| on a variant along the limit schedule.

    B0 and K_p0 are joint 1's of ``base`` (default the preset); k and c the arm file's (the
    paper's), read as c_t = 0, c_b = c (``absolute``) or c_t = c, c_b = 0 (``relative``). The
    two-inertia drive runs on the batched engine at the step the engine chooses for its fastest
    mode, links and motors together (:attr:`agrosim.plan.Plan.modes`, refined from the default
    as the loop stiffens), the paper's at the engine's default step (both agree with the adaptive
    engine to < 1e-9 m on this path).
    """
    arm = load_parameters(model)
    base = base or preset()
    b0, kp0 = float(base.B[0]), float(base.kp[0])
    rows = []
    for reading in readings:
        case = variant(variant_name, damper=reading, tail_s=LIMIT_TAIL_S)
        paper = get(ENGINE).simulate(build_plan(case, model))
        for s in scales:
            drive = paper_limit_drive(arm, reading, float(s), b0, kp0)
            engine = get(ENGINE)
            plan = build_plan(replace(case, drive=drive), model)
            h = engine.step_for(plan).timestep_s  # type: ignore[attr-defined]
            two = engine.simulate(plan)
            gap = float(np.max(np.abs(two.error - paper.error)))
            rows.append(
                {
                    "reading": reading,
                    "scale": float(s),
                    "motor_kp_nm_per_rad": float(drive.kp[0]),
                    "rotor_inertia_kgm2": float(drive.B[0]),
                    "motor_kd_nms_per_rad": float(drive.kd[0]),
                    "timestep_s": h,
                    "gap_m": gap,
                    "gap_times_kp": gap * float(drive.kp[0]),
                }
            )
    return rows


def drive_report(
    drive: TwoInertiaDrive,
    profile: str = choices.DEFAULT_PROFILE,
    compensation: str = choices.DEFAULT_COMPENSATION,
    model: str | Path | None = None,
) -> list[dict[str, Any]]:
    """Per Table 1 variant: max ‖Δp‖ and the drive report (lists per joint) over the motion."""
    plans = [
        build_plan(variant(v, drive=drive, profile=profile, compensation=compensation), model)
        for v in TABLE1_VARIANTS
    ]
    r = get(ENGINE).simulate_batch(plans)
    assert r.peak_motor_torque_nm is not None
    assert r.saturated_fraction is not None and r.peak_motor_speed_radps is not None
    return [
        {
            "variant": v,
            "profile": profile,
            "compensation": compensation,
            "max_norm_error_m": float(r.max_norm_error_motion_m[i]),
            "peak_motor_torque_nm": r.peak_motor_torque_nm[i].tolist(),
            "saturated_fraction": r.saturated_fraction[i].tolist(),
            "peak_motor_speed_radps": r.peak_motor_speed_radps[i].tolist(),
            "torque_limit_nm": list(drive.torque_limit_nm),
            "speed_limit_rad_per_s": list(drive.speed_limit_rad_per_s),
        }
        for i, v in enumerate(TABLE1_VARIANTS)
    ]


def feedforward_under_saturation(
    drive: TwoInertiaDrive,
    profile: str = choices.REAL_DRIVE_PROFILE,
    model: str | Path | None = None,
) -> list[dict[str, Any]]:
    """The nominal feedforward on variant III: with the drive's own limit and a clipping one."""
    rows = []
    for label, d in (
        ("drive's limit", drive),
        ("clipping limit", drive.with_values(torque_limit_nm=SATURATING_TORQUE_LIMIT_NM)),
    ):
        plan = build_plan(
            variant("III", drive=d, profile=profile, compensation="feedforward"), model
        )
        r = get(ENGINE).simulate_batch([plan])
        assert r.saturated_fraction is not None and r.peak_motor_torque_nm is not None
        rows.append(
            {
                "limit": label,
                "torque_limit_nm": list(d.torque_limit_nm),
                "max_norm_error_m": float(r.max_norm_error_motion_m[0]),
                "saturated_fraction": r.saturated_fraction[0].tolist(),
                "peak_motor_torque_nm": r.peak_motor_torque_nm[0].tolist(),
            }
        )
    return rows


def numerics(
    table: list[dict[str, Any]], halved: list[dict[str, Any]], key: str = "max_norm_error_m"
) -> dict[str, float]:
    """The batched engine's error on a table of figures, estimated by halving its step.

    RK4's error at h is ≈ 16/15 of the change from h to h/2 (Richardson extrapolation: the
    error C h⁴ falls by 15/16 of itself; the scheme is fourth-order at the profile's breakpoints
    and the clip's switches too, tests). Halving, not doubling: the default step is already the
    largest the engine accepts for the paper's arm (:data:`agrosim.choices.RK4_MAX_STEP_RATE`).

    Returns:
        {"max_m": the largest estimate over the cells [m], "cells": how many}.
    """
    est = [abs(a[key] - b[key]) * 16 / 15 for a, b in zip(table, halved, strict=True)]
    return {"max_m": float(max(est)), "cells": len(est)}

"""The Pinocchio audit of the paper: every printed coefficient and equation, right or wrong.

Each item is named by the paper's symbol or equation number and judged against Pinocchio on the
same model file. Inertial items are judged against a copy of the Pinocchio model with J_X = 0, the
paper's assumption (:func:`agrosim.model.pinocchio.without_axial_inertia`); IK items against round
trips through the forward kinematics (4)–(6). An item *agrees* when its largest error over all
samples, relative to the largest magnitude of the reference over the same samples, is at most
:data:`AGREEMENT_REL`; otherwise it *disagrees*, and the corrected expression is given and checked
against Pinocchio to the same tolerance.

Pinocchio counterparts (h(q, q̇) = rnea(q, q̇, 0) − G(q), e_i the unit rate of joint i):
``d111, d222, d332, d333`` = crba's M11, M22, M23, M33; ``d121`` = h2(q, e1) = −½ ∂M11/∂θ2;
``d131`` = h3(q, e1) = −½ ∂M11/∂θ3; ``d232`` = h3(q, e2) = −½ ∂M22/∂θ3;
``M2st, M3st`` = computeGeneralizedGravity's G2, G3; ``eq1..eq3`` = rnea(q, q̇, q̈).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agrosim.model import ArmParameters
from agrosim.model import pinocchio as pm
from agrosim.physics.kinematics import forward
from agrosim.physics.printed import printed_coefficients
from agrosim.scenario import TABLE1_VARIANTS, variant
from agrosim.studies.agreement import max_errors, three_way

AGREEMENT_REL = 1e-9
"""Largest relative error of an item that *agrees* (double precision leaves ~1e-15)."""
IK_SCALE_M = 2.0
"""Reach l2 + l3 [m]: IK round-trip errors are made relative to it."""

Array = NDArray[np.float64]


@dataclass(frozen=True)
class AuditItem:
    """The verdict on one printed item."""

    id: str
    """The paper's symbol or equation number (``d111`` … ``M3st``, ``eq1`` … ``eq9``)."""
    status: str
    """``agrees`` or ``disagrees``."""
    max_abs_error: float
    """Largest absolute error of the printed form over the samples [unit]."""
    max_rel_error: float
    """``max_abs_error`` over the reference's largest magnitude."""
    unit: str
    printed: str
    """The expression as printed."""
    judge: str
    """What it is compared with."""
    corrected: str | None = None
    """For a disagreement: the corrected expression."""
    corrected_max_abs_error: float | None = None
    corrected_max_rel_error: float | None = None
    note: str = ""


@dataclass(frozen=True)
class Samples:
    """Configurations, rates and accelerations the audit evaluates at."""

    q: Array
    qd: Array
    qdd: Array
    n_random: int


def samples(
    arm: ArmParameters, n_random: int = 1000, seed: int = 0, per_path: int = 200
) -> Samples:
    """``n_random`` seeded random states plus ``per_path`` states along each Table 1 path.

    Random angles cover (−π, π) on every joint, rates the paper's ±2π rad/s, accelerations
    ±50 rad/s²; the path states are the IK reference's (q, q̇, q̈).
    """
    rng = np.random.default_rng(seed)
    q = [rng.uniform(-np.pi, np.pi, (n_random, 3))]
    qd = [rng.uniform(-2 * np.pi, 2 * np.pi, (n_random, 3))]
    qdd = [rng.uniform(-50, 50, (n_random, 3))]
    for name in TABLE1_VARIANTS:
        s = variant(name)
        _, a, b, c = s.reference(arm, np.linspace(0, s.duration_s, per_path))
        q.append(a)
        qd.append(b)
        qdd.append(c)
    return Samples(np.vstack(q), np.vstack(qd), np.vstack(qdd), n_random)


def _item(
    id_: str,
    unit: str,
    printed: str,
    judge: str,
    value: Array,
    reference: Array,
    corrected: str | None = None,
    corrected_value: Array | None = None,
    note: str = "",
) -> AuditItem:
    abs_e, rel_e = max_errors(value, reference)
    status = "agrees" if rel_e <= AGREEMENT_REL else "disagrees"
    c_abs = c_rel = None
    if status == "disagrees":
        if corrected is None or corrected_value is None:
            # The printed formula is right for the paper's arm but not for this model file (its
            # centres of mass are not at mid-link, or it has axial inertia): reported as such.
            note = (note + "; " if note else "") + (
                "no erratum: the model file departs from the paper's assumptions (centres of "
                "mass at mid-link, no axial inertia), which this printed formula relies on"
            )
        else:
            c_abs, c_rel = max_errors(corrected_value, reference)
    else:
        corrected = None
    return AuditItem(id_, status, abs_e, rel_e, unit, printed, judge, corrected, c_abs, c_rel, note)


# --- Coefficients d_ijk and static moments -------------------------------------------------------

PRINTED = {
    "d111": "J_Y1 + J_Y2 c2² + J_Y3 c23² + ¼ m2 l2² c2² + m3 (l2² c2² + l2 l3 c2 c23 + ¼ l3² c23²)",
    "d121": "J_Y2 s2 c2 + J_Y3 s23 c23 + ¼ m2 l2² s2 c2 + m3 (l2² s2 c2 + ½ l2 l3 (s2 c23 + c2 s23)"
    " + ¼ l3² s23 c23)",
    "d131": "J_Y3 s23 c23 + m3 (½ l2 l3 c2 c23 + ¼ l3² s23 c23)",
    "d222": "J_Z2 + J_Z3 + ¼ m2 l2² + m3 (l2² + l2 l3 c3 + ¼ l3²)",
    "d332": "J_Z3 + m3 (½ l2 l3 c3 + ¼ l3²)",
    "d232": "½ m3 l2 l3 s3",
    "d333": "¼ m3 l3² + J_Z3",
    "M2st": "[½ m2 l2 c2 + m3 (½ l3 c23 + l2 c2)] g",
    "M3st": "½ m3 l3 c23 g",
    "eq1": "θ1'' d111 − 2 θ1' θ2' d121 − 2 θ1' θ3' d131 = M1",
    "eq2": "θ2'' d222 + θ3'' d332 − θ1'² d121 + 2 θ2' θ3' d232 + θ3'² d232 + M2st = M2",
    "eq3": "θ3'' d333 + θ2'' d332 − θ1'² d131 + M3st = M3",
    "eq7": "θ1 = arctg(p_y, p_z)",
    "eq8": "θ2 = arctg(b, a) + arctg2(√(a² + b² − c²), c)",
    "eq9": "θ3 = arctg2(√(1 − d²), d)",
}
CORRECTED = {
    "d131": "J_Y3 s23 c23 + m3 (½ l2 l3 c2 s23 + ¼ l3² s23 c23)",
    "eq1": "θ1'' d111 − 2 θ1' θ2' d121 − 2 θ1' θ3' d131 = M1, with d131 corrected",
    "eq2": "θ2'' d222 + θ3'' d332 + θ1'² d121 − 2 θ2' θ3' d232 − θ3'² d232 + M2st = M2",
    "eq3": "θ3'' d333 + θ2'' d332 + θ1'² d131 + θ2'² d232 + M3st = M3, with d131 corrected",
    "eq7": "θ1 = arctg(p_y, p_x)",
    "eq9": "θ3 = −arctg2(√(1 − d²), d) with the printed + of eq. (8); + belongs to its − branch",
}


def corrected_d131(arm: ArmParameters, q: Array) -> Array:
    """d131 with the misprinted c23 of its second term replaced by s23 [kg·m²]."""
    t2, t23 = q[..., 1], q[..., 1] + q[..., 2]
    s23, c23 = np.sin(t23), np.cos(t23)
    return arm.J_Y3 * s23 * c23 + arm.m3 * (
        0.5 * arm.l2 * arm.l3 * np.cos(t2) * s23 + 0.25 * arm.l3**2 * s23 * c23
    )


def audit_coefficients(arm0: ArmParameters, model0: Any, s: Samples) -> list[AuditItem]:
    """The nine printed coefficients against Pinocchio (both with J_X = 0)."""
    q = s.q
    d = printed_coefficients(arm0, q)
    M = pm.mass_matrix(model0, q)
    G = pm.gravity(model0, q)
    e = np.eye(3)
    h1 = pm.velocity_terms(model0, q, np.broadcast_to(e[0], q.shape))
    h2 = pm.velocity_terms(model0, q, np.broadcast_to(e[1], q.shape))
    refs = {
        "d111": (M[:, 0, 0], "crba M11"),
        "d121": (h1[:, 1], "rnea h2(q, e1) = −½ ∂M11/∂θ2"),
        "d131": (h1[:, 2], "rnea h3(q, e1) = −½ ∂M11/∂θ3"),
        "d222": (M[:, 1, 1], "crba M22"),
        "d332": (M[:, 1, 2], "crba M23"),
        "d232": (h2[:, 2], "rnea h3(q, e2) = −½ ∂M22/∂θ3"),
        "d333": (M[:, 2, 2], "crba M33"),
        "M2st": (G[:, 1], "computeGeneralizedGravity G2"),
        "M3st": (G[:, 2], "computeGeneralizedGravity G3"),
    }
    corrected_values = {"d131": corrected_d131(arm0, q)}
    items = []
    for key, (ref, judge) in refs.items():
        unit = "N·m" if key.startswith("M") else "kg·m²"
        items.append(
            _item(
                key,
                unit,
                PRINTED[key],
                judge,
                np.broadcast_to(d[key], ref.shape),
                ref,
                CORRECTED.get(key),
                corrected_values.get(key),
            )
        )
    return items


# --- Equations of motion (1)–(3) -----------------------------------------------------------------


def equations_lhs(arm0: ArmParameters, s: Samples, corrected: bool) -> Array:
    """Left-hand sides of eqs (1)–(3), as printed or corrected, (n, 3) [N·m]."""
    d = printed_coefficients(arm0, s.q)
    d131 = corrected_d131(arm0, s.q) if corrected else d["d131"]
    (w1, w2, w3), (a1, a2, a3) = s.qd.T, s.qdd.T
    sign = -1.0 if corrected else 1.0  # the corrected eq. 2 and 3 flip the printed signs
    eq1 = a1 * d["d111"] - 2 * w1 * w2 * d["d121"] - 2 * w1 * w3 * d131
    eq2 = (
        a2 * d["d222"]
        + a3 * d["d332"]
        + sign * (-(w1**2) * d["d121"] + 2 * w2 * w3 * d["d232"] + w3**2 * d["d232"])
        + d["M2st"]
    )
    eq3 = a3 * d["d333"] + a2 * d["d332"] - sign * w1**2 * d131 + d["M3st"]
    if corrected:
        eq3 = eq3 + w2**2 * d["d232"]
    return np.stack([eq1, eq2, eq3], axis=-1)


def audit_equations(arm0: ArmParameters, model0: Any, s: Samples) -> list[AuditItem]:
    """Eqs (1)–(3) as printed, as a whole, against ``rnea(q, q̇, q̈)``."""
    tau = pm.inverse_dynamics(model0, s.q, s.qd, s.qdd)
    printed, fixed = equations_lhs(arm0, s, False), equations_lhs(arm0, s, True)
    notes = {
        "eq1": "the form of eq. (1) is right; it fails only through the misprinted d131",
        "eq2": "all three velocity-product terms carry the wrong sign",
        "eq3": "the centrifugal term −θ1'² d131 has the wrong sign and the term θ2'² d232 is "
        "missing",
    }
    items = []
    for i, key in enumerate(("eq1", "eq2", "eq3")):
        items.append(
            _item(
                key,
                "N·m",
                PRINTED[key],
                "rnea(q, q̇, q̈)",
                printed[:, i],
                tau[:, i],
                CORRECTED[key],
                fixed[:, i],
                notes[key],
            )
        )
    return items


# --- Inverse kinematics (7)–(9) ------------------------------------------------------------------


def _ik(arm: ArmParameters, p: Array, eq7: Callable[[Array], Array], eq9_sign: float) -> Array:
    """IK with eq. (8) as printed (+), a chosen eq. (7), and eq. (9) times ``eq9_sign``."""
    px, py, pz = p.T
    lam, l2, l3 = arm.lambda1, arm.l2, arm.l3
    t1 = eq7(p)
    a = 2 * l2 * (px * np.cos(t1) + py * np.sin(t1))
    b = 2 * l2 * (pz - lam)
    c = px**2 + py**2 + pz**2 + lam**2 + l2**2 - l3**2 - 2 * pz * lam
    t2 = np.arctan2(b, a) + np.arctan2(np.sqrt(np.clip(a**2 + b**2 - c**2, 0, None)), c)
    d = (px**2 + py**2 + (pz - lam) ** 2 - l2**2 - l3**2) / (2 * l2 * l3)
    t3 = eq9_sign * np.arctan2(np.sqrt(np.clip(1 - d**2, 0, None)), d)
    return np.stack([t1, t2, t3], axis=-1)


def ik_points(arm: ArmParameters, n: int = 1000, seed: int = 1) -> Array:
    """Random reachable points of P away from the base axis and the workspace boundary [m]."""
    rng = np.random.default_rng(seed)
    q = np.column_stack(
        [
            rng.uniform(-np.pi, np.pi, n),
            rng.uniform(-np.pi, np.pi, n),
            rng.uniform(0.05, np.pi - 0.05, n) * rng.choice([-1, 1], n),
        ]
    )
    p = forward(arm, q)
    return p[np.hypot(p[:, 0], p[:, 1]) > 1e-3]


def audit_ik(arm: ArmParameters, n: int = 1000) -> list[AuditItem]:
    """Eqs (7)–(9) as printed against FK round trips: |FK(IK(p)) − p| over random points."""
    p = ik_points(arm, n)

    def eq7_printed(x: Array) -> Array:
        return np.arctan2(x[:, 1], x[:, 2])

    def eq7_fixed(x: Array) -> Array:
        return np.arctan2(x[:, 1], x[:, 0])

    def trip(eq7: Callable[[Array], Array], sign: float) -> Array:
        return forward(arm, _ik(arm, p, eq7, sign))

    judge = "FK (4)–(6) round trip |FK(IK(p)) − p|, relative to the reach l2 + l3"
    good = trip(eq7_fixed, -1.0)
    scale = np.full_like(p, IK_SCALE_M)

    def rel_item(key: str, value: Array, corrected_value: Array | None, note: str) -> AuditItem:
        # Relative to the reach: pass references scaled so that max |reference| = l2 + l3.
        return _item(
            key,
            "m",
            PRINTED[key],
            judge,
            value - p + scale,
            scale,
            CORRECTED.get(key),
            None if corrected_value is None else corrected_value - p + scale,
            note,
        )

    return [
        rel_item(
            "eq7",
            trip(eq7_printed, -1.0),
            good,
            "arctg(p_y, p_z) is a misprint of arctg(p_y, p_x): θ1 is the azimuth of P",
        ),
        rel_item("eq8", good, None, "right as printed, with eqs (7) and (9) corrected"),
        rel_item(
            "eq9",
            trip(eq7_fixed, +1.0),
            good,
            "the printed sign puts the elbow on the other side of the branch eq. (8) chose",
        ),
    ]


def run_audit(
    arm: ArmParameters, model: Any, mj_model: Any, n_random: int = 1000
) -> dict[str, Any]:
    """The whole audit: three-way agreement, coefficients, equations, IK."""
    s = samples(arm, n_random)
    arm0 = arm.with_axial_inertia(0.0)
    model0 = pm.without_axial_inertia(model)
    items = (
        audit_coefficients(arm0, model0, s)
        + audit_equations(arm0, model0, s)
        + audit_ik(arm, n_random)
    )
    return {
        "tolerance_rel": AGREEMENT_REL,
        "samples": {"random": s.n_random, "along_table1_paths": int(s.q.shape[0] - s.n_random)},
        "axial_inertia_note": "inertial items are judged with J_X = 0 (the paper's value) in both"
        " the printed formulas and Pinocchio's model; the model file holds"
        f" J_X = {arm.J_X2:g} kg·m² because MuJoCo needs it > 0",
        "three_way": three_way(arm, model, mj_model, s),
        "items": [asdict(i) for i in items],
    }


def consequence(model: str | Path | None = None) -> list[dict[str, Any]]:
    """Max |Δp| with printed vs corrected eqs (1)–(3) and their largest gap, per variant."""
    from agrosim.engines import get
    from agrosim.plan import build_plan

    fixed_engine, printed_engine = get("analytic"), get("analytic", equations="printed")
    rows = []
    for name in TABLE1_VARIANTS:
        plan = build_plan(variant(name), model)
        fixed = fixed_engine.simulate(plan)
        printed = printed_engine.simulate(plan)
        T = plan.duration_s
        rows.append(
            {
                "variant": name,
                "max_abs_error_motion_corrected_m": fixed.max_abs_error_m(T).tolist(),
                "max_abs_error_motion_printed_m": printed.max_abs_error_m(T).tolist(),
                "max_pointwise_gap_m": np.abs(printed.error - fixed.error).max(axis=0).tolist(),
            }
        )
    return rows


def audit_report(model: str | Path | None = None) -> dict[str, Any]:
    """The whole audit of ``model`` and the consequence of the printed equations, JSON-ready."""
    import mujoco
    import pinocchio

    from agrosim.model import load_mujoco, load_parameters
    from agrosim.model.files import resolve

    path = resolve(model)
    report = run_audit(load_parameters(path), pm.load_pinocchio(path), load_mujoco(path))
    file = path.resolve()
    try:
        report["model_file"] = str(file.relative_to(Path.cwd()))
    except ValueError:
        report["model_file"] = str(file)
    report["versions"] = {"pinocchio": pinocchio.__version__, "mujoco": mujoco.__version__}
    report["consequence"] = consequence(path)
    return report

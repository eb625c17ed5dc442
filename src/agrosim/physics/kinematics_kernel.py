"""The IK of a straight line, compiled: :func:`~agrosim.physics.kinematics.joint_motion` fused.

The same formulas as :func:`agrosim.physics.kinematics.inverse` (eqs 7–9, with the audit's
corrections) and :func:`~agrosim.physics.kinematics.joint_motion` (q̇ and q̈ in closed form in
the arm's cylindrical frame), one point at a time, on P = p0 + s u, v = ṡ u, a = s̈ u of a line
— so the line, the angles, the rates and the accelerations are one pass over the samples, with
no temporaries (tests: equal to the numpy functions to 1e-12).

A point the numpy functions would refuse (not finite, out of reach, on the base axis, at a
singular pose) is not judged here: the kernel reports that one is there, and the caller runs
the numpy functions, whose refusal names the point. Importing this module imports numba, so
:meth:`agrosim.scenario.path.Reference.at` uses it only where numba is already loaded (by an
engine that needs it).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from agrosim.physics.kinematics import BASE_AXIS_TOLERANCE_M, SINGULARITY_TOLERANCE


@numba.njit(cache=True)
def line_joint_motion(p0, u, s, sd, sdd, l2, l3, lam, sign, p, q, qd, qdd):
    """Fill p, q, qd, qdd (n, 3) for the n samples s, ṡ, s̈ of the line p0 + s u.

    Returns:
        The index of the first point the numpy functions would refuse, or −1.
    """
    inner, outer = abs(l2 - l3), l2 + l3
    singular = SINGULARITY_TOLERANCE * l2 * l3 * (l2 + l3)
    for i in range(s.size):
        px, py, pz = p0[0] + s[i] * u[0], p0[1] + s[i] * u[1], p0[2] + s[i] * u[2]
        p[i, 0], p[i, 1], p[i, 2] = px, py, pz
        if not (math.isfinite(px) and math.isfinite(py) and math.isfinite(pz)):
            return i
        r = math.hypot(px, py)
        dist = math.hypot(r, pz - lam)
        if dist > outer or dist < inner or r < BASE_AXIS_TOLERANCE_M:
            return i
        # inverse(): eqs (7)-(9)
        t1 = math.atan2(py, px)
        a_ = 2 * l2 * (px * math.cos(t1) + py * math.sin(t1))
        b = 2 * l2 * (pz - lam)
        c = px**2 + py**2 + pz**2 + lam**2 + l2**2 - l3**2 - 2 * pz * lam
        root = math.sqrt(max(a_**2 + b**2 - c**2, 0.0))
        t2 = math.atan2(b, a_) + sign * math.atan2(root, c)
        if t2 > math.pi:
            t2 -= 2 * math.pi
        elif t2 <= -math.pi:
            t2 += 2 * math.pi
        d = (px**2 + py**2 + (pz - lam) ** 2 - l2**2 - l3**2) / (2 * l2 * l3)
        t3 = -sign * math.atan2(math.sqrt(max(1 - d**2, 0.0)), d)
        q[i, 0], q[i, 1], q[i, 2] = t1, t2, t3
        # joint_motion(): the cylindrical closed form
        s1, c1 = math.sin(t1), math.cos(t1)
        s2, c2 = math.sin(t2), math.cos(t2)
        s23, c23 = math.sin(t2 + t3), math.cos(t2 + t3)
        rho = l2 * c2 + l3 * c23
        if abs(-rho * l2 * l3 * math.sin(t3)) < singular:
            return i
        rho3 = -l3 * s23
        rho2 = -l2 * s2 + rho3
        z3 = l3 * c23
        z2 = l2 * c2 + z3
        det2 = rho2 * z3 - rho3 * z2
        vx, vy, vz = sd[i] * u[0], sd[i] * u[1], sd[i] * u[2]
        v_r, v_phi = c1 * vx + s1 * vy, c1 * vy - s1 * vx
        w1 = v_phi / rho
        w2 = (z3 * v_r - rho3 * vz) / det2
        w3 = (rho2 * vz - z2 * v_r) / det2
        qd[i, 0], qd[i, 1], qd[i, 2] = w1, w2, w3
        ax, ay, az = sdd[i] * u[0], sdd[i] * u[1], sdd[i] * u[2]
        sq2, sq23 = w2 * w2, (w2 + w3) ** 2
        a_r = c1 * ax + s1 * ay + rho * w1 * w1 + l2 * c2 * sq2 + l3 * c23 * sq23
        a_z = az + l2 * s2 * sq2 + l3 * s23 * sq23
        a_phi = c1 * ay - s1 * ax
        qdd[i, 0] = (a_phi - 2 * v_r * w1) / rho
        qdd[i, 1] = (z3 * a_r - rho3 * a_z) / det2
        qdd[i, 2] = (rho2 * a_z - z2 * a_r) / det2
    return -1


def compiled_line_motion(
    p0: np.ndarray, u: np.ndarray, s: np.ndarray, sd: np.ndarray, sdd: np.ndarray,
    l2: float, l3: float, lam: float, sign: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:  # fmt: skip
    """(p, q, q̇, q̈), each (n, 3), of the line's samples; ``None`` if a point must be refused."""
    n = s.size
    p, q, qd, qdd = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    bad = line_joint_motion(
        np.ascontiguousarray(p0, dtype=float), np.ascontiguousarray(u, dtype=float),
        np.ascontiguousarray(s.reshape(-1)), np.ascontiguousarray(sd.reshape(-1)),
        np.ascontiguousarray(sdd.reshape(-1)), l2, l3, lam, sign, p, q, qd, qdd,
    )  # fmt: skip
    return None if bad >= 0 else (p, q, qd, qdd)

"""How closely the linearised modes match MuJoCo's linearisation and the simulated ringing.

Run: ``python validation/modal_agreement.py``. Prints, per pose and damper reading, the largest
relative gap between the eigenvalues of :mod:`agrosim.physics.modes` and those of MuJoCo's
``mjd_transitionFD`` (its Euler step inverted; and log(μ)/h, plain and Richardson-extrapolated);
then the damped-sine fit of variant III's ring after braking (MuJoCo) and of a small release
from rest (the analytic equations, scipy) against the linearised modes.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from agrosim import build_plan, engines, variant
from agrosim.choices import DAMPER
from agrosim.model import load_parameters
from agrosim.physics.dynamics import terms
from agrosim.physics.kinematics import inverse
from agrosim.physics.modes import paper_drive_matrices, paper_drive_modes
from agrosim.studies.claims import braking_ring
from agrosim.studies.damped_sines import fit_damped_sines
from agrosim.studies.linearisation import (
    arm_model,
    euler_inverse_eigenvalues,
    relative_gaps,
    richardson_eigenvalues,
)

POSES = {
    "end of III": (-0.3, 1.25, 1.0),
    "start of III": (0.5, 0.5, 0.0),
    "far reach": (1.8, 0.0, 1.2),
    "near the column": (0.3, 0.25, 1.8),
}


def main() -> None:
    arm = load_parameters()
    k, c = arm.stiffness_nm_per_rad, arm.damping_nms_per_rad
    print("largest relative eigenvalue gap, physics.modes vs MuJoCo mjd_transitionFD")
    print(f"{'pose':18s}{'damper':>10s}{'Euler inverted':>16s}{'Richardson':>12s}{'plain':>10s}")
    for name, p in POSES.items():
        q = inverse(arm, np.array(p))
        for d in DAMPER.values:
            m = arm_model(k, c, d)  # type: ignore[arg-type]
            ref = [x.eigenvalue for x in paper_drive_modes(arm, q, reading=d)]  # type: ignore[arg-type]
            inv = relative_gaps(euler_inverse_eigenvalues(m, q), ref).max()
            rich, plain = richardson_eigenvalues(m, q, 2e-5, 3e-4, "EULER")
            print(
                f"{name:18s}{d:>10s}{inv:16.1e}{relative_gaps(rich, ref).max():12.1e}"
                f"{relative_gaps(plain, ref).max():10.1e}"
            )
    ring = braking_ring(arm, engines.get("mujoco").simulate(build_plan(variant("III"))))
    print("\nvariant III's ring after braking (MuJoCo), 3-mode fit vs the linearised end pose")
    for fm in ring.fit.modes:
        lin = ring.nearest_linear(fm)
        print(
            f"  fit {fm.frequency_hz:9.5f} Hz ζ {fm.zeta:.5f} |A| {1e3 * fm.amplitude_norm:.4f} mm;"
            f" linear {lin.f_d_hz:9.5f} Hz ζ {lin.zeta:.5f}; gaps f "
            f"{abs(fm.frequency_hz - lin.f_d_hz) / lin.f_d_hz:.1e}, ζ "
            f"{abs(fm.zeta - lin.zeta) / lin.zeta:.1e}"
        )
    print("\nrelease from rest at q* + 1e-5 rad per joint (analytic equations, DOP853)")
    for name, p in POSES.items():
        q = inverse(arm, np.array(p))
        q_eq = paper_drive_matrices(arm, q)[0]
        kk, cc = np.array(k), np.array(c)

        def rhs(_t, y, q=q, kk=kk, cc=cc):
            M, h, G = terms(arm, y[:3], y[3:])
            return np.concatenate(
                [y[3:], np.linalg.solve(M, kk * (q - y[:3]) - cc * y[3:] - h - G)]
            )

        t = np.arange(0.0, 0.4, 1e-3)
        y0 = np.concatenate([q_eq + 1e-5, np.zeros(3)])
        sol = solve_ivp(rhs, (0, t[-1]), y0, method="DOP853", t_eval=t, rtol=1e-12, atol=1e-14)
        fit = fit_damped_sines(t, sol.y[:3].T - q_eq, 3)
        lin = paper_drive_modes(arm, q)
        gf = max(
            abs(f.frequency_hz - m.f_d_hz) / m.f_d_hz for f, m in zip(fit.modes, lin, strict=True)
        )
        gz = max(abs(f.zeta - m.zeta) / m.zeta for f, m in zip(fit.modes, lin, strict=True))
        print(f"  {name:18s} largest gap f_d {gf:.1e}, ζ {gz:.1e}")


if __name__ == "__main__":
    main()

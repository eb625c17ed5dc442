"""Finite-difference linearisation of the MuJoCo arm at rest, to audit :mod:`agrosim.physics.modes`.

``mujoco.mjd_transitionFD`` returns the Jacobian A_d = ∂x_{n+1}/∂x_n of one integrator step,
x = (δqpos, qvel) (MuJoCo API reference, "mjd_transitionFD"). MuJoCo 4.0.1 refuses the RK4
integrator there ("mjd_transitionFD: RK4 integrator is not supported"), so only first-order
steppers can be differenced. Two ways to continuous-time eigenvalues λ:

* **log(μ)/h** of the eigenvalues μ of A_d: exact for the exact flow (μ = e^{λh}); for a
  first-order stepper it carries an O(h) error, which :func:`richardson_eigenvalues` removes by
  Richardson extrapolation over h, h/2, h/4 (λ_h is analytic in h: A_d is rational in h).
* **Inverting the stepper** (:func:`continuous_jacobian_euler`): MuJoCo's semi-implicit Euler
  with implicit damping switched off (``mjDSBL_EULERDAMP``) is v' = v + h a(q, v),
  q' = q + h v' (MuJoCo docs, "Numerical integration"). Its Jacobian is
  [[I + h²X, h(I + hY)], [hX, I + hY]] with X = ∂a/∂q, Y = ∂a/∂v, so X = A_d[v, q]/h and
  Y = (A_d[v, v] − I)/h exactly, and A_c = [[0, I], [X, Y]] is the continuous-time state matrix,
  free of any integration error.

Error budget: central differences have truncation error O(ε² ∂³a) — only gravity is nonlinear
in q at rest, ≈ 2e-10 (ε/1e-4)² relative on the 8.6 Hz mode — and rounding O(u/ε) in A_d, which
log(μ)/h amplifies by 1/h. With the inverted Euler step at ε = 1e-6 the eigenvalues agree with
the QEP's to ~1e-11 … 1e-10 (tests/test_modes.py); plain log(μ)/h at the engine's step 2.5e-4 s
is off by ~1e-3 (first order in h).
"""

from __future__ import annotations

import copy
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from agrosim.choices import DEFAULT_DAMPER, MUJOCO_TIMESTEP_S, DamperReading
from agrosim.engines.mujoco import static_equilibrium_mujoco
from agrosim.model import compiled
from agrosim.physics.drives import configure_mujoco

Array = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


def linearisation_model(
    m: mujoco.MjModel, timestep_s: float, integrator: str = "EULER", eulerdamp: bool = False
) -> mujoco.MjModel:
    """Copy of ``m`` with another step [s], integrator and Euler implicit damping.

    Args:
        m: Configured arm model (:func:`agrosim.physics.drives.configure_mujoco`).
        timestep_s: Step h [s].
        integrator: ``EULER``, ``IMPLICIT`` or ``IMPLICITFAST`` (RK4 is refused by
            ``mjd_transitionFD``).
        eulerdamp: Keep Euler's implicit joint damping (``mjDSBL_EULERDAMP`` cleared).
    """
    out = copy.copy(m)
    out.opt.timestep = timestep_s
    out.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    if eulerdamp:
        out.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP)
    else:
        out.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP)
    return out


def rest_data(m: mujoco.MjModel, q_cmd: ArrayLike) -> mujoco.MjData:
    """Data at rest in MuJoCo's own static equilibrium with the springs commanded ``q_cmd``.

    qpos = θ* (:func:`agrosim.engines.mujoco.static_equilibrium_mujoco`), qvel = 0,
    ctrl = (θ_cmd, 0): the position actuators hold the command, the velocity actuators are fed a
    zero rate (the held command), as in the engine after the motion ends.
    """
    q_cmd = np.asarray(q_cmd, dtype=float)
    d = mujoco.MjData(m)
    d.qpos[:] = static_equilibrium_mujoco(m, q_cmd, d)
    d.qvel[:] = 0.0
    d.ctrl[:] = np.concatenate([q_cmd, np.zeros(m.nu - q_cmd.size)])
    mujoco.mj_forward(m, d)
    return d


def transition_matrix(
    m: mujoco.MjModel, q_cmd: ArrayLike, eps: float = 1e-6, centered: bool = True
) -> Array:
    """A_d = ∂x_{n+1}/∂x_n (2nv + na square) of one step of ``m`` at rest (:func:`rest_data`)."""
    d = rest_data(m, q_cmd)
    n = 2 * m.nv + m.na
    A = np.zeros((n, n))
    mujoco.mjd_transitionFD(m, d, eps, centered, A, None, None, None)
    return A


def _upper(lam: ComplexArray) -> ComplexArray:
    lam = lam[lam.imag >= 0]
    return lam[np.argsort(np.abs(lam))]


def log_eigenvalues(A: Array, timestep_s: float) -> ComplexArray:
    """λ = log(μ)/h for the eigenvalues μ of A_d, Im λ ≥ 0, sorted by |λ| [1/s]."""
    mu = np.linalg.eigvals(A).astype(complex)
    return _upper(np.log(mu) / timestep_s)


def continuous_jacobian_euler(A: Array, timestep_s: float) -> Array:
    """A_c = [[0, I], [X, Y]] from a semi-implicit Euler A_d without implicit damping (module doc).

    Args:
        A: (2nv, 2nv) transition matrix of :func:`linearisation_model` with ``EULER``,
            ``eulerdamp=False``.
        timestep_s: Its step h [s].
    """
    nv = A.shape[0] // 2
    X = A[nv:, :nv] / timestep_s
    Y = (A[nv:, nv:] - np.eye(nv)) / timestep_s
    return np.block([[np.zeros((nv, nv)), np.eye(nv)], [X, Y]])


def euler_inverse_eigenvalues(
    m: mujoco.MjModel, q_cmd: ArrayLike, timestep_s: float = MUJOCO_TIMESTEP_S, eps: float = 1e-6
) -> ComplexArray:
    """Continuous-time eigenvalues (Im ≥ 0, by |λ|) from the inverted Euler step [1/s]."""
    me = linearisation_model(m, timestep_s, "EULER", eulerdamp=False)
    A = transition_matrix(me, q_cmd, eps)
    return _upper(np.linalg.eigvals(continuous_jacobian_euler(A, timestep_s)).astype(complex))


def _match(ref: ComplexArray, lam: ComplexArray) -> ComplexArray:
    return np.array([lam[np.argmin(np.abs(lam - r))] for r in ref])


def richardson_eigenvalues(
    m: mujoco.MjModel,
    q_cmd: ArrayLike,
    timestep_s: float = 2e-5,
    eps: float = 1e-3,
    integrator: str = "EULER",
    levels: int = 3,
) -> tuple[ComplexArray, ComplexArray]:
    """log(μ)/h at steps h, h/2, …, h/2^(levels−1), Richardson-extrapolated for an O(h) stepper.

    λ_h = λ + c1 h + c2 h² + …; each level eliminates the next power (Richardson's deferred
    approach to the limit; e.g. Dahlquist & Björck, *Numerical Methods*, §7.2).

    Returns:
        (extrapolated λ, plain λ at the largest step h), each Im ≥ 0, sorted by |λ| [1/s].
    """
    steps = [timestep_s / 2**j for j in range(levels)]
    lams = []
    for h in steps:
        A = transition_matrix(linearisation_model(m, h, integrator, eulerdamp=True), q_cmd, eps)
        lams.append(log_eigenvalues(A, h))
    table = [lams[0]] + [_match(lams[0], x) for x in lams[1:]]
    for order in range(1, levels):
        f = 2.0**order
        table = [(f * table[i + 1] - table[i]) / (f - 1) for i in range(len(table) - 1)]
    return table[0], lams[0]


def arm_model(
    stiffness: ArrayLike,
    damping: ArrayLike,
    damper: DamperReading = DEFAULT_DAMPER,
    model: str | Path | None = None,
) -> mujoco.MjModel:
    """A copy of the compiled arm with its drives set to k [N·m/rad], c [N·m·s/rad], reading."""
    m = copy.copy(compiled(model))
    configure_mujoco(m, stiffness, damping, damper)
    return m


def relative_gaps(lam: ComplexArray, reference: ArrayLike) -> NDArray[np.float64]:
    """|λ − λ_ref| / |λ_ref| for each reference eigenvalue and its nearest one in ``lam``."""
    ref = np.asarray(reference, dtype=complex)
    got = np.array([lam[np.argmin(np.abs(lam - r))] for r in ref])
    return np.abs(got - ref) / np.abs(ref)

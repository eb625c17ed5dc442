"""The motor command of two-inertia drives: θ_cmd, θ̇_cmd and τ_ff for every compensation.

The compensations mean what they mean for the paper's drive (:mod:`agrosim.control.compensation`),
computed from the controller's model (the nominal arm and drive, possibly wrong by
``controller_mass_scale`` and ``controller_stiffness_scale``, and never knowing a payload):

* ``none``: θ_cmd = q_r, θ̇_cmd = q̇_r, τ_ff = 0 — the paper's setup carried over to the motor
  loop. At rest the link sags by G/k + G/K_p (both springs in series).
* ``static``: the static deflection pre-compensated — θ_cmd = q_r + G(q_r)/k with gravity
  feedforward τ_ff = G(q_r), so that at rest k(θ − q) = G and K_p(θ_cmd − θ) + τ_ff = G hold with
  q = q_r: the link sits on its reference (the static part of the feedforward below).
* ``feedforward``: the inversion of the elastic joint, in which the link angle is a flat output
  (Spong 1987; De Luca & Book 2008, §13.1.2). The link equation gives the transmission torque it
  needs, τ_s = M q̈ + h + G + c_b q̇; with c_t > 0 the deflection e = θ − q obeys the stable filter
  c_t ė + k e = τ_s (:mod:`agrosim.control.filters`, from rest), with c_t = 0 it is e = τ_s/k;
  then ė, ë follow from the exact τ_s, τ̇_s, τ̈_s and the motor must supply τ_m = B θ̈ + τ_s. The
  command is θ_cmd = θ, θ̇_cmd = θ̇, τ_ff = B θ̈ + τ_s: with the nominal model the PD terms vanish
  and the link follows the reference exactly — until the clip saturates τ_m. θ̈ needs q⃛ (c_t > 0)
  or q⁗ (c_t = 0), so the reference must be jerk-limited (``scurve``, ``smooth-jerk``; ``sine``
  too) or have a continuous jerk (c_t = 0: ``smooth-jerk``, ``sine``).
* ``feedback``: the feedforward plus link-side feedback on the motor command,
  θ_cmd = θ_ff + γ(q_r − q) (a link encoder's correction of the motor setpoint, as for the paper's
  drive). The engines close it: this command carries θ_ff + γ q_r, θ̇_ff + γ q̇_r and
  :attr:`MotorLaw.link_feedback_gain`, and the motor torque subtracts γ(K_p q + K_d q̇).

q and its derivatives up to q⁗ come from the jet IK (:meth:`Reference.jet`), τ and its derivatives
from the jet inverse dynamics (:func:`~agrosim.physics.dynamics.inverse_dynamics_jet`): exact up to
rounding (checked against ``pinocchio.rnea`` and finite differences in the tests).
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from agrosim.control.chebyshev import PiecewiseChebyshev
from agrosim.control.filters import FirstOrderFilter
from agrosim.errors import DriveError
from agrosim.model import ArmParameters
from agrosim.physics.dynamics import gravity, gravity_jacobian, inverse_dynamics_jet
from agrosim.physics.two_inertia import TwoInertiaDrive
from agrosim.scenario import Scenario
from agrosim.scenario.path import Reference
from agrosim.scenario.segments import JetMotion, ReferenceMotion

Array = NDArray[np.float64]

FORCING_NODE_S = 2e-3
"""Spacing of the exact τ_s, τ̇_s samples whose cubic Hermite interpolant drives the deflection
filter [s]. Its error h⁴ max|τ_s⁗| / 384 is below 1e-6 N·m on the Table 1 paths; through k it is
below 1e-10 rad of deflection."""
CELL_S = 1e-2
"""Cells of the Chebyshev representation in which the feedforward is sampled [s]: the exact
inversion (jets, filter) is evaluated at the cells' Chebyshev points only, and every other time
from the polynomials. Their error is below 1e-8 of each channel's scale (tests): what they see
are the deflection filter's tiny kinks at its forcing's 2 ms nodes (below rounding without
transmission damping)."""
DEGREE = 11
"""Polynomial degree per cell."""
ONE_SIDED_S = 1e-10
"""How far inside a smooth piece its one-sided limits at a breakpoint are sampled [s]."""
CHANNELS = 9
"""θ_cmd (3) [rad], θ̇_cmd (3) [rad/s], τ_ff (3) [N·m]."""


def link_feedback_gain(scenario: Scenario) -> float:
    """γ of the link-side feedback the engines close around a two-inertia motor loop [1].

    The scenario's feedback gain under ``feedback``, else 0 (no link-side feedback).
    """
    return float(scenario.feedback_gain) if scenario.compensation == "feedback" else 0.0


def scaled_arm(arm: ArmParameters, mass_scale: float) -> ArmParameters:
    """The arm with every link mass and inertia scaled (a controller's model error)."""
    if mass_scale == 1.0:
        return arm
    names = ("m2", "m3", "J_Y1", "J_X2", "J_Y2", "J_Z2", "J_X3", "J_Y3", "J_Z3")
    return replace(arm, **{n: mass_scale * getattr(arm, n) for n in names})


class Inversion:
    """The exact flat-output inversion of one reference for one controller model (module doc).

    Channels: θ (3), θ̇ (3), τ_m = B θ̈ + τ_s (3), q (3), q̇ (3). Built once per reference and
    controller (:func:`inversion`): the feedforward and the feedback of a case, and cases that
    differ only in the plant, share it.
    """

    def __init__(
        self, reference: ReferenceMotion, arm: ArmParameters, drive: TwoInertiaDrive
    ) -> None:
        """Check the profile and solve the deflection filter.

        Raises:
            DriveError: the inversion is unbounded on this reference's profile.
        """
        self.reference, self.arm, self.drive = reference, arm, drive
        self._order = 3 if np.all(drive.c_t > 0) else 4  # θ̈ needs q⃛, or q⁗ if c_t = 0
        self._check_profile()
        self._filter = self._deflection_filter() if np.any(drive.c_t > 0) else None
        self._inside: PiecewiseChebyshev | None = None

    def _check_profile(self) -> None:
        rigid = bool(np.any(self.drive.c_t == 0))
        need = 3 if rigid else 2
        what = "q⁗ (some c_t = 0)" if rigid else "q⃛"
        if not isinstance(self.reference, JetMotion):
            raise DriveError(
                f"the feedforward of a two-inertia drive needs {what} of the reference, which "
                "this motion does not give"
            )
        have = self.reference.continuous_derivatives
        if have < need:
            if isinstance(self.reference, Reference):
                ok = "smooth-jerk or sine" if rigid else "scurve, smooth-jerk or sine"
                fix = f"; use --profile {ok}"
            else:
                fix = " (its pieces join with a jump in that derivative)"
            raise DriveError(
                f"the feedforward of a two-inertia drive needs {what}, which this motion makes "
                f"unbounded (it is continuous up to derivative {have} only){fix}"
            )

    def _torques(self, t: Array) -> tuple[Array, ...]:
        """(q, q̇, q̈, τ_s, τ̇_s, τ̈_s) at times t along the reference, each t.shape + (3,).

        τ̈_s (which needs q⁗) only when a joint has c_t = 0; zeros otherwise.
        """
        assert isinstance(self.reference, JetMotion)  # checked at construction
        qj = self.reference.jet(self.arm, t, self._order)
        tau = inverse_dynamics_jet(self.arm, qj).derivatives()
        qd = qj.derivatives()
        cb = self.drive.c_b
        ts, tsd = tau[0] + cb * qd[1], tau[1] + cb * qd[2]
        tsdd = tau[2] + cb * qd[3] if self._order == 4 else np.zeros_like(ts)
        return qd[0], qd[1], qd[2], ts, tsd, tsdd

    def _deflection_filter(self) -> FirstOrderFilter:
        """c_t ė + k e = τ_s(t) for the joints with c_t > 0 (others are given e = τ_s/k)."""
        from scipy.interpolate import CubicHermiteSpline, PPoly

        edges = (0.0, *self.reference.breakpoints_s)
        pieces = []
        for lo, hi in itertools.pairwise(edges):
            nodes = np.linspace(lo, hi, max(2, int(np.ceil((hi - lo) / FORCING_NODE_S)) + 1))
            inner = nodes.copy()
            inner[0], inner[-1] = lo + ONE_SIDED_S, hi - ONE_SIDED_S  # the piece's own limits
            pieces.append((nodes, inner))
        _, _, _, ts, tsd, _ = self._torques(np.concatenate([inner for _, inner in pieces]))
        cells, xs, at = [], [], 0
        for nodes, _ in pieces:
            n = nodes.size
            spline = CubicHermiteSpline(nodes, ts[at : at + n], tsd[at : at + n], axis=0)
            cells.append(spline.c)
            xs.append(spline.x[:-1])
            at += n
        x = np.concatenate([*xs, [edges[-1]]])
        forcing = PPoly.construct_fast(np.concatenate(cells, axis=1), x)
        rest = gravity(self.arm, self.reference.at(self.arm, np.array([-1.0, edges[-1] + 1.0]))[1])
        ct = np.where(self.drive.c_t > 0, self.drive.c_t, 1.0)  # rigid joints: unused channels
        return FirstOrderFilter(forcing, self.drive.k, ct, rest[0], rest[1])

    def flat_outputs(self, t: Array) -> tuple[Array, Array, Array, Array, Array]:
        """(θ, θ̇, τ_m = B θ̈ + τ_s, q, q̇) of the exact inversion at times ``t`` (module doc)."""
        t = np.asarray(t, dtype=float)
        q, qd, qdd, ts, tsd, tsdd = self._torques(t)
        k, ct, B = self.drive.k, self.drive.c_t, self.drive.B
        rigid = ct == 0
        e, ed, edd = ts / k, tsd / k, tsdd / k
        if self._filter is not None:
            ef, _ = self._filter(t)
            safe = np.where(rigid, 1.0, ct)
            edf = (ts - k * ef) / safe
            eddf = (tsd - k * edf) / safe
            e, ed, edd = (np.where(rigid, a, b) for a, b in ((e, ef), (ed, edf), (edd, eddf)))
        return q + e, qd + ed, B * (qdd + edd) + ts, q, qd

    def _exact(self, t: Array) -> Array:
        return np.concatenate(self.flat_outputs(t), axis=-1)

    def _at_rest(self, t: Array) -> Array:
        """The channels before the motion and after it, in closed form, (n, 15).

        The link rests at its start or end pose, τ_s = G(q) and its rates vanish; a damped
        joint's deflection relaxes by the filter (exactly), a rigid one's is G/k.
        """
        _, q, _, _ = self.reference.at(self.arm, t)
        ts = gravity(self.arm, q)
        k, ct, B = self.drive.k, self.drive.c_t, self.drive.B
        e, ed, edd = ts / k, np.zeros_like(ts), np.zeros_like(ts)
        if self._filter is not None:
            ef, _ = self._filter(t)
            safe = np.where(ct == 0, 1.0, ct)
            edf = (ts - k * ef) / safe
            e = np.where(ct == 0, e, ef)
            ed = np.where(ct == 0, ed, edf)
            edd = np.where(ct == 0, edd, -k * edf / safe)
        zero = np.zeros_like(q)
        return np.concatenate([q + e, ed, B * edd + ts, q, zero], axis=-1)

    def channels(self, t: Array) -> Array:
        """(θ, θ̇, τ_m, q, q̇) at times ``t`` (n,), (n, 15), sampled through the cells."""
        flat = np.asarray(t, dtype=float).reshape(-1)
        out = np.empty((flat.size, 15))
        inside = (flat >= 0) & (flat <= self.reference.duration_s)
        if inside.any():
            if self._inside is None:
                edges = (0.0, *self.reference.breakpoints_s)
                self._inside = PiecewiseChebyshev(self._exact, edges, CELL_S, DEGREE)
            out[inside] = self._inside(flat[inside])
        if (~inside).any():
            out[~inside] = self._at_rest(flat[~inside])
        return out

    def link_torque(self, t: Array) -> Array:
        """M q̈ + h + G along the reference at times ``t`` [N·m] (for the Pinocchio audit)."""
        _, qd, _, ts, _, _ = self._torques(np.asarray(t, dtype=float))
        return ts - self.drive.c_b * qd


@functools.lru_cache(maxsize=64)
def inversion(reference: ReferenceMotion, arm: ArmParameters, drive: TwoInertiaDrive) -> Inversion:
    """The inversion of ``reference`` for the controller model (``arm``, ``drive``), built once."""
    return Inversion(reference, arm, drive)


class MotorLaw:
    """The command of one scenario's two-inertia drives, from the controller's model."""

    channels = CHANNELS

    def __init__(
        self,
        reference: ReferenceMotion,
        scenario: Scenario,
        arm: ArmParameters,
        drive: TwoInertiaDrive,
    ) -> None:
        """Build the command once (module doc).

        Args:
            reference: The commanded motion.
            scenario: Gives the compensation, the controller's model errors and γ.
            arm: The nominal arm (what the controller knows).
            drive: The nominal drive (the controller knows it; the plant has it).

        Raises:
            DriveError: the feedforward cannot be bounded on this reference's profile.
        """
        self.reference = reference
        self.compensation = scenario.compensation
        self.arm = scaled_arm(arm, float(scenario.controller_mass_scale))
        self.drive = drive.with_values(
            stiffness_nm_per_rad=tuple(drive.k * float(scenario.controller_stiffness_scale))
        )
        self.link_feedback_gain = link_feedback_gain(scenario)
        self.inversion: Inversion | None = None
        if self.compensation in ("feedforward", "feedback"):
            self.inversion = inversion(reference, self.arm, self.drive)

    def values(self, t: Array) -> Array:
        """(θ_cmd, θ̇_cmd, τ_ff) stacked at times ``t`` (any shape), ``t.shape + (9,)``."""
        t = np.asarray(t, dtype=float)
        comp = self.compensation
        if comp == "none":
            _, q, qd, _ = self.reference.at(self.arm, t)
            return np.concatenate([q, qd, np.zeros_like(q)], axis=-1)
        if comp == "static":
            _, q, qd, _ = self.reference.at(self.arm, t)
            G = gravity(self.arm, q)
            Gd = np.einsum("...ij,...j->...i", gravity_jacobian(self.arm, q), qd)
            k = self.drive.k
            return np.concatenate([q + G / k, qd + Gd / k, G], axis=-1)
        assert self.inversion is not None
        c = self.inversion.channels(t)
        g = self.link_feedback_gain
        out = np.concatenate(
            [c[:, 0:3] + g * c[:, 9:12], c[:, 3:6] + g * c[:, 12:15], c[:, 6:9]], axis=-1
        )
        return out.reshape((*t.shape, CHANNELS))

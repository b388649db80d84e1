"""The foot as a real support: the ground wrench on a flat foot and its contact limits.

The foot is the root link, held still by the ground. Planar, in the world frame of the foot (x
forward, z up), the ground's wrench on the foot about the ankle p is w = (Fx, Fz, My): the rate of
the whole chain's momentum less gravity (the foot is massless in pinbal's bodies),

    F = hdot_lin - m g_vec          (Fx = m c''x,  Fz = m (c''z + g))
    M_p = hdot_ang,G + (c - p) x F   (the angular momentum rate about the fixed ankle, less gravity's moment)

with h_G Pinocchio's centroidal momentum. hdot is affine in the joint accelerations a, which are
affine in tau (a = M^-1 (tau - n(q, v))): w = A(q, v) tau + b(q, v).

Centre of pressure: the ground wrench is a pure force at the point (x_cop, -h) of the sole, h
below the ankle, so M_p,y = (r x F)_y = -h Fx - x_cop Fz, i.e. x_cop = -(My + h Fx) / Fz, measured
forward from the ankle. The limits, each linear in w (the CoP multiplied by Fz > 0):

    heel <= x_cop <= toe:    -My - h Fx - toe Fz <= 0   and   My + h Fx + heel Fz <= 0   ("tips")
    Fz >= Fz_min:            -Fz <= -Fz_min                                               ("lifts")
    |Fx| <= mu Fz:           Fx - mu Fz <= 0   and   -Fx - mu Fz <= 0                     ("slips")

so G w <= g0 and, on the controls, C(x) tau <= d(x) with C = G A, d = g0 - G b. The state
derivative of the constraint value G w(x, tau) - g0 at fixed tau is G dw/dx, with
dw/dx = dw/dx|_a + dw/da da/dx (``computeCentroidalDynamicsDerivatives``, ``computeABADerivatives``).
This Pinocchio implementation is the reference; C, d and the state derivatives run compiled
(``pinbal.model.compiled_contact``, from the compiled ABA) for the bodies where they agree with it.

With a massless foot and the ankle about 0 -1 0, My = -tau_ankle exactly: the CoP limit at rest and
zero acceleration (Fz = m g, Fx = 0) is |tau_ankle| <= m g x (toe or heel), the paper's 70 N m.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from lxml import etree

from pinbal.model.body import Body
from pinbal.model.compiled_contact import compiled_contact, constraint_at, rows_at
from pinbal.settings import BalanceSettings

DEFAULT_FRICTION = BalanceSettings.friction  # 0.8
DEFAULT_FZ_MIN = 0.0  # N
ANKLE_MOTOR_FACTOR = 10.0  # with the contact as the ankle's limit, its box is this many times the paper's
REASONS = ("tips", "tips", "lifts", "slips", "slips")  # of the rows of G w <= g0
REMEMBERED_STATES = 4096  # (C, d) kept per state: a solve's forward pass and the next linearisation share them


@dataclass(frozen=True)
class Sole:
    """The foot's sole: heel and toe x from the ankle (m, heel < toe), and its depth h below it."""

    heel: float
    toe: float
    height: float


def sole_of(body: Body) -> Sole:
    """The bottom face of the foot's box collision, heel and toe scaled by the body's foot scale."""
    foot = etree.fromstring(body.urdf_xml.encode()).find("link[@name='foot']")
    box = next(c for c in foot.findall("collision") if c.find("geometry/box") is not None)
    origin = box.find("origin")
    xyz = np.zeros(3) if origin is None else np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
    ankle = body.model.jointPlacements[1].translation
    length, _, depth = (float(v) for v in box.find("geometry/box").get("size").split())
    centre = xyz - ankle
    scale = body.foot_scale
    return Sole(heel=scale * (centre[0] - 0.5 * length), toe=scale * (centre[0] + 0.5 * length),
                height=-(centre[2] - 0.5 * depth))


class Contact:
    """The ground wrench w = (Fx, Fz, My) of one body and its contact limits G w <= g0, with the
    torque box that goes with them (``u_lower``, ``u_upper``): the body's, the ankle's widened by
    ANKLE_MOTOR_FACTOR (the paper's ankle bound is the static CoP limit that the contact replaces)."""

    def __init__(self, body: Body, friction: float = DEFAULT_FRICTION, fz_min: float = DEFAULT_FZ_MIN):
        if not (np.isfinite(friction) and friction >= 0.0):
            raise ValueError(f"friction coefficient {friction} must be finite and non-negative")
        self.body, self.friction, self.fz_min = body, float(friction), float(fz_min)
        self.sole = sole_of(body)
        self.n = body.nq
        self._model, self._data = body.model, body.model.createData()
        self._ankle = np.array(body.model.jointPlacements[1].translation)
        self._gravity = np.array(body.model.gravity.linear)
        self._remembered: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        s, mu = self.sole, self.friction
        self.G = np.array([[-s.height, -s.toe, -1.0], [s.height, s.heel, 1.0], [0.0, -1.0, 0.0],
                           [1.0, -mu, 0.0], [-1.0, -mu, 0.0]])
        self.g0 = np.array([0.0, 0.0, -self.fz_min, 0.0, 0.0])
        self.u_upper = np.array(body.tau_limit, dtype=float)
        self.u_upper[0] *= ANKLE_MOTOR_FACTOR / body.foot_scale  # the contact, not the box, bounds the ankle
        self.u_lower = -self.u_upper
        self.compiled = compiled_contact(self)  # pinbal.model.compiled_contact's arrays, None: Pinocchio's rows

    def _wrench_of_data(self):
        """w and the arm (r_x, r_z) = c - p from the data's centroidal momentum rate (filled by the
        Pinocchio call before). Planar: My = hdot_ang,y + (r x F)_y = hdot_ang,y + r_z Fx - r_x Fz."""
        data, gravity, ankle = self._data, self._gravity, self._ankle
        rate, com, mass = data.dhg, data.com[0], data.mass[0]
        linear = rate.linear
        fx, fz = linear[0] - mass * gravity[0], linear[2] - mass * gravity[2]
        rx, rz = com[0] - ankle[0], com[2] - ankle[2]
        return np.array((fx, fz, rate.angular[1] + rz * fx - rx * fz)), (rx, rz)

    @staticmethod
    def _about_ankle(d_hdot, arm):
        """d(Fx, Fz, My) (3, n) from d(hdot) (6, n) at a fixed arm."""
        rx, rz = arm
        return np.array((d_hdot[0], d_hdot[2], d_hdot[4] + rz * d_hdot[0] - rx * d_hdot[2]))

    def _at(self, q, v, a):
        """w(q, v, a) and its partial derivatives [dw/dq dw/dv dw/da] (3, 3n)."""
        model, data, n = self._model, self._data, self.n
        _, dhdot_dq, dhdot_dv, dhdot_da = (m.reshape(6, n) for m in  # eigenpy returns one column 1-d
                                           pin.computeCentroidalDynamicsDerivatives(model, data, q, v, a))
        wrench, arm = self._wrench_of_data()
        com_jacobian = pin.jacobianCenterOfMass(model, data, q, False).reshape(3, n)
        dw = self._about_ankle(np.hstack((dhdot_dq, dhdot_dv, dhdot_da)), arm)
        dw[2, :n] += com_jacobian[2] * wrench[0] - com_jacobian[0] * wrench[1]  # the arm moves with q
        return wrench, dw

    def wrench(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """w = (Fx, Fz, My) (N, N, N m) at the joint torques tau."""
        a = pin.aba(self._model, self._data, q, v, tau)
        pin.computeCentroidalMomentumTimeVariation(self._model, self._data, q, v, a)
        return self._wrench_of_data()[0]

    def linear_form(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(A, b) with w = A tau + b at this (q, v): A = dw/da M^-1 (dhdot/da = A_G, the centroidal
        momentum matrix), b = w(tau = 0). (pin's binding of computeMinverse returns the whole
        symmetric M^-1.)"""
        model, data, n = self._model, self._data, self.n
        minv = pin.computeMinverse(model, data, q).reshape(n, n)
        momentum_matrix = pin.ccrba(model, data, q, v).reshape(6, n)
        pin.computeCentroidalMomentumTimeVariation(model, data, q, v, pin.aba(model, data, q, v, np.zeros(n)))
        b, arm = self._wrench_of_data()
        return self._about_ankle(momentum_matrix, arm) @ minv, b

    def wrench_jacobian(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """dw/dx (3, 2n) at fixed tau, x = (q, v)."""
        n = self.n
        da_dq, da_dv, _ = pin.computeABADerivatives(self._model, self._data, q, v, tau)
        da_dx = np.hstack((da_dq.reshape(n, n), da_dv.reshape(n, n)))
        _, dw = self._at(q, v, self._data.ddq.copy())  # ddq: ABA's at tau
        return dw[:, : 2 * n] + dw[:, 2 * n :] @ da_dx

    def constraint(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(C, d): the contact limits C tau <= d at the state x = (q, v), compiled where it can be
        (remembered for the last REMEMBERED_STATES states: read only)."""
        key = x.tobytes()
        known = self._remembered.get(key)
        if known is not None:
            return known
        if self.compiled is not None:
            C, d = constraint_at(self.compiled, x)
        else:
            A, b = self.linear_form(x[: self.n], x[self.n :])
            C, d = self.G @ A, self.g0 - self.G @ b
        C.flags.writeable = d.flags.writeable = False
        if len(self._remembered) >= REMEMBERED_STATES:
            self._remembered.clear()
        self._remembered[key] = (C, d)
        return C, d

    def constraint_jacobian(self, x: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """d/dx (C(x) tau - d(x)) = G dw/dx (5, 2n), at fixed tau."""
        if self.compiled is not None:
            return rows_at(self.compiled, x[None], tau[None])[2][0]
        return self.G @ self.wrench_jacobian(x[: self.n], x[self.n :], tau)

    def rows(self, xs: np.ndarray, us: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """C (N, 5, n), d (N, 5) at the states xs (N, 2n) and the state derivatives Cx (N, 5, 2n) of
        C u - d at (xs, us): in one compiled call where it can be."""
        if self.compiled is not None:
            return rows_at(self.compiled, xs, us)
        C, d = (np.array(r) for r in zip(*(self.constraint(x) for x in xs)))
        return C, d, np.array([self.constraint_jacobian(x, u) for x, u in zip(xs, us)])

    def reference_rows(self, x: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pinocchio's C, d at x and Cx at (x, tau), the reference of ``pinbal.model.compiled_contact``."""
        A, b = self.linear_form(x[: self.n], x[self.n :])
        return self.G @ A, self.g0 - self.G @ b, self.G @ self.wrench_jacobian(x[: self.n], x[self.n :], tau)

    def violation(self, xs: np.ndarray, us: np.ndarray) -> float:
        """The largest excess max(0, C(x_i) u_i - d(x_i)) over a plan's knots (N or N m)."""
        worst = 0.0
        for x, u in zip(xs, us):
            C, d = self.constraint(x)
            worst = max(worst, float(np.max(C @ u - d)))
        return worst

    def extremes(self, sim) -> dict:
        """Over the closed loop ``sim`` (a ``pinbal.control.simulate.Simulation``): the centre of pressure
        farthest from the ankle (m, signed), the smallest Fz (N) and the largest |Fx| / Fz; and the
        contact failure, if any. The centre of pressure and |Fx| / Fz are over the steps the ground
        pushes up (Fz > 0; None if it never does), Fz over every applied step."""
        applied = sim.wrenches[np.all(np.isfinite(sim.wrenches), axis=1)]
        pressed = applied[applied[:, 1] > 0.0]
        if len(pressed) == 0:
            return {"cop_peak": None, "fz_min": float(applied[:, 1].min()) if len(applied) else None,
                    "friction_peak": None, "contact_failure": sim.contact_failure}
        cop = np.array([self.centre_of_pressure(w) for w in pressed])
        return {"cop_peak": float(cop[np.argmax(np.abs(cop))]), "fz_min": float(applied[:, 1].min()),
                "friction_peak": float(np.max(np.abs(pressed[:, 0]) / pressed[:, 1])),
                "contact_failure": sim.contact_failure}

    def centre_of_pressure(self, wrench: np.ndarray) -> float:
        """x_cop = -(My + h Fx) / Fz, m forward of the ankle (nan when Fz <= 0)."""
        fx, fz, my = wrench
        return float(-(my + self.sole.height * fx) / fz) if fz > 0.0 else float("nan")

    def broken(self, wrench: np.ndarray, tolerance: float = 1e-9) -> list[str]:
        """The limits the wrench breaks ("tips", "lifts", "slips"), none when it is feasible."""
        excess = self.G @ wrench - self.g0
        scale = tolerance * (1.0 + np.abs(wrench).max())
        return sorted({reason for reason, e in zip(REASONS, excess) if e > scale})

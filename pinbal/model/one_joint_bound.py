"""The largest push a one-joint body can balance, by hand: no controller does better.

A single joint turning by phi >= 0 away from upright (the way the push turns it), inertia I about
the ankle, mass m with its centre at height l, torque limit u: I phi'' = m g l sin(phi) - tau with
0 <= tau <= u. Braking at the full torque from the push on slows phi fastest (the comparison
principle for one degree of freedom), and the body can come back only if it stops where gravity's
torque is below u, sin(phi_s) < u / (m g l), and within the ankle's bound. The bound is the
largest push whose braking does, on pinbal's dynamics: semi-implicit Euler at the step T,

    w_k+1 = w_k + T (m g l sin(phi_k) - u) / I,    phi_k+1 = phi_k + T w_k+1,    w_0 = |dv| per N s x p,

found by bisection. As T -> 0 it tends to the energy balance I w0^2 / 2 = u phi* - m g l (1 - cos
phi*), phi* = arcsin(u / (m g l)) (with the paper's one-link body, 17.21 N s; at T = 0.01 s,
17.45 N s: the discrete braking stops a push the continuous one cannot). With a loop delay of d
steps (``pinbal.control.sensing``) the first d steps coast, tau = 0, and the braking starts after.

A push that lasts (``pinbal.push_shape``) adds its generalised force Q_k(phi) = J' f_k to
gravity's torque, from rest. The comparison principle still holds while m g l sin(phi) + Q_k(phi)
grows with phi (for a horizontal force f at height h, while f h tan(phi) < m g l, true for every
push balanced here): full braking gives the least phi at every step, so a push is lost if, braked
fully, the body passes the ankle's bound, or is still turning after the push with gravity's torque
at u (``braking="full"``, the bound). The body is saved by the controller that brakes fully but
never past a stop, then holds still while the push is weaker than u (``braking="hold"``): a push
this controller balances bounds the best one from below. For an impulse, a delay and a rectangle
the two are the same; for a long half-sine full braking stops the body before the push's peak,
and a controller that knows the push leans into it first, up to the full-braking bound.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pinocchio as pin

from pinbal.errors import InputError
from pinbal.model.body import Body
from pinbal.model.perturbation import push_velocity
from pinbal.model.push_site import Site
from pinbal.push_shape import IMPULSE, PushShape
from pinbal.settings import TIME_STEP

BISECTIONS = 60  # halvings of the bracket [0, 2 MAX]: to the last bits of a double


def one_joint_bound(body: Body, direction: int = 1, dt: float = TIME_STEP, delay_steps: int = 0,
                    shape: PushShape = IMPULSE, braking: str = "full") -> float:
    """The bound (N s) of a one-joint body pushed forward (``direction`` 1) or backward (-1), on the
    box support (the ankle's torque limit, whatever the centre of pressure), at the step ``dt``;
    with a loop delay of ``delay_steps``, the body coasts that many steps at zero torque first (no
    torque acts on the push before it is sensed: ``pinbal.control.sensing``); ``shape``: the push's
    duration, profile, site and angle (``pinbal.push_shape``). ``braking`` (module docstring):
    "full", the largest push that full braking does not prove lost (no controller passes it);
    "hold", the largest push that the braking-and-holding controller balances (one reaches it)."""
    if body.nq != 1:
        raise InputError(f"{body.name} has {body.nq} joints: the exact bound is for a body of one joint")
    model, data, upright = body.model, body.model.createData(), np.zeros(1)
    inertia = float(pin.crba(model, data, upright)[0, 0])
    weight = body.total_mass * -float(model.gravity.linear[2]) * float(pin.centerOfMass(model, data, upright)[2])
    torque = float(body.tau_limit[0])
    turn = float(push_velocity(body, float(direction), shape=replace(shape, duration=0.0))[0])  # rad/s per N s
    sign = 1.0 if turn > 0 else -1.0  # phi = sign q
    ankle = float(body.q_upper[0]) if turn > 0 else -float(body.q_lower[0])  # rad to the ankle's bound
    site, shares = Site(body, shape.site), shape.step_shares(dt)
    unit_force = shape.impulse(float(direction)) / dt  # N per N s of push and unit share

    def recovers(push: float) -> bool:
        phi, rate = 0.0, (abs(turn) * push if shape.impulsive else 0.0)
        step = 0
        while rate > 0 or step < len(shares):
            pushing = 0.0 if step >= len(shares) else \
                sign * float(site.torque(np.array([sign * phi]), shares[step] * push * unit_force)[0])
            if step >= len(shares) and weight * math.sin(phi) >= torque:
                return False  # gravity's torque has reached the brake's: it can never stop
            brake = 0.0 if step < delay_steps else torque
            stopping = inertia * rate / dt + weight * math.sin(phi) + pushing  # the torque that stops it this step
            if braking == "hold" and stopping <= brake:
                rate = 0.0  # it holds (never braked past a stop)
            else:
                rate += dt * (weight * math.sin(phi) + pushing - brake) / inertia
            phi += dt * rate
            if phi > ankle:
                return False
            step += 1
            if braking == "full" and rate <= 0 and step >= len(shares):
                return True  # stopped after the push: full braking does not prove it lost
        return weight * math.sin(phi) < torque

    low, high = 0.0, 2.0 * math.sqrt(2.0 * torque * math.pi / inertia) / abs(turn)  # beyond any stop
    if not shape.impulsive:
        high += 2.0 * torque * shape.duration / abs(float(site.torque(upright, unit_force * dt)[0]))
    for _ in range(BISECTIONS):
        middle = (low + high) / 2
        low, high = (middle, high) if recovers(middle) else (low, middle)
    return low

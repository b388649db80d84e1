"""The largest impulse a one-joint body can balance, by hand: no controller does better.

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
"""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from pinbal.errors import InputError
from pinbal.model.body import Body
from pinbal.model.perturbation import push_velocity
from pinbal.settings import TIME_STEP

BISECTIONS = 60  # halvings of the bracket [0, 2 MAX]: to the last bits of a double


def one_joint_bound(body: Body, direction: int = 1, dt: float = TIME_STEP, delay_steps: int = 0) -> float:
    """The bound (N s) of a one-joint body pushed forward (``direction`` 1) or backward (-1), on the
    box support (the ankle's torque limit, whatever the centre of pressure), at the step ``dt``;
    with a loop delay of ``delay_steps``, the body coasts that many steps at zero torque first (no
    torque acts on the push before it is sensed: ``pinbal.control.sensing``)."""
    if body.nq != 1:
        raise InputError(f"{body.name} has {body.nq} joints: the exact bound is for a body of one joint")
    model, data, upright = body.model, body.model.createData(), np.zeros(1)
    inertia = float(pin.crba(model, data, upright)[0, 0])
    weight = body.total_mass * -float(model.gravity.linear[2]) * float(pin.centerOfMass(model, data, upright)[2])
    torque = float(body.tau_limit[0])
    turn = float(push_velocity(body, float(direction))[0])  # rad/s per N s, its sign the way the push turns
    ankle = -float(body.q_lower[0]) if turn < 0 else float(body.q_upper[0])  # rad to the ankle's bound

    def recovers(push: float) -> bool:
        phi, rate, step = 0.0, abs(turn) * push, 0
        while rate > 0:
            brake = torque if step >= delay_steps else 0.0
            if weight * math.sin(phi) >= torque or phi > ankle:
                return False  # gravity's torque has reached the brake's: it can never stop
            rate += dt * (weight * math.sin(phi) - brake) / inertia
            phi += dt * rate
            step += 1
        return weight * math.sin(phi) < torque and phi <= ankle

    low, high = 0.0, 2.0 * math.sqrt(2.0 * torque * math.pi / inertia) / abs(turn)  # beyond any stop
    for _ in range(BISECTIONS):
        middle = (low + high) / 2
        low, high = (middle, high) if recovers(middle) else (low, middle)
    return low

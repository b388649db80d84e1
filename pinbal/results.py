"""What a result is: the summary of one simulated closed loop, built by one function with one
fall rule, for ``pinbal solve``/``lqr`` (``pinbal.run``) and ``pinbal reproduce`` alike."""
from __future__ import annotations

import numpy as np

from pinbal.problem import BalanceProblem
from pinbal.simulate import Controller, Simulation, contact_extremes, simulate
from pinbal.strategy import strategy_of

FIRST_MOTION = 0.01  # rad


def summarise(problem: BalanceProblem, controller: str, sim: Simulation, extra: dict) -> dict:
    """The summary of a closed loop. ``cost`` is the paper's criterion (plus the terminal value) of
    the simulated trajectory; a closed loop that diverges to a non-finite state counts as falling
    (``pinbal.simulate.falls`` alone would call NaN upright). ``stop_impulse`` (N m s) and
    ``stops_reached`` say whether the body's stops caught the controller."""
    body = problem.body
    contact = problem.contact
    if contact is not None:  # the foot as a real support: its extremes over the closed loop
        extra = {"support": "contact", "friction": contact.friction, **contact_extremes(contact, sim), **extra}
    return {
        "body": body.source, "push": float(problem.push), "foot_scale": body.foot_scale,
        "controller": controller, "cost": problem.cost(sim.xs, sim.us),
        "falls": bool(sim.falls or not np.all(np.isfinite(sim.xs))), "ankle_saturated": sim.ankle_saturated,
        "strategy": strategy_of(body.joint_names, sim.q, problem.push),
        "stop_impulse": sim.stop_impulse, "stops_reached": sim.stops_reached,
        "joints": list(body.joint_names), "q_min": sim.q.min(axis=0).tolist(),
        "q_max": sim.q.max(axis=0).tolist(), "tau_peak": np.abs(sim.us).max(axis=0).tolist(),
        "tau0": sim.us[0].tolist(), "first_motion": first_motion(sim.q),
        "horizon": problem.horizon * problem.dt,
        "velocity_weight": problem.criterion.velocity_weight, **extra,
    }


def without_stops(problem: BalanceProblem, law: Controller, sim: Simulation) -> dict:
    """For a closed loop that a stop caught: ``falls_without_stops``, whether the same controller
    falls on the model without stops (then the stop saved it); nothing when no stop engaged."""
    if not sim.stops_reached:
        return {}
    free = simulate(problem.dynamics, problem.x0, law, problem.horizon, stops=False,
                    contact=problem.contact)
    return {"falls_without_stops": bool(free.falls or not np.all(np.isfinite(free.xs)))}


def first_motion(q: np.ndarray) -> list[int]:
    """Per joint, the sign of its first excursion beyond FIRST_MOTION rad (0: never)."""
    signs = []
    for column in q.T:
        beyond = np.flatnonzero(np.abs(column) > FIRST_MOTION)
        signs.append(int(np.sign(column[beyond[0]])) if len(beyond) else 0)
    return signs

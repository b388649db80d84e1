"""Joint limits as perfectly inelastic stops, inside the time step (a time-stepping impact).

After the free semi-implicit Euler velocity v_f = v + T a, the joints A whose free step
q + T v_f would leave [q_lower, q_upper] are stopped exactly on their limits l_A: the new
velocity is the mass-weighted projection of v_f onto the constraint S v+ = b,

    v+ = argmin |v+ - v_f|_M^2  s.t.  S v+ = b,  b = (l_A - q_A) / T,
       = v_f + G (b - S v_f),    G = M^-1 S' (S M^-1 S')^-1,

so that q+ = q + T v+ lands on l_A. The ankle (the first joint, between the foot and the leg) has
no stop: its torque reaches the ground through the foot, whose centre of pressure bounds it
(the ankle torque limit), and a stop would apply an unbounded torque there (the body would lean
on it instead of tipping over the edge of the foot). Past its limits the body falls. The stop's impulse M (v+ - v_f) = S' lambda,
lambda = (S M^-1 S')^-1 (b - S v_f), is the plastic impact of the stopped joints: the rest of
the chain feels it through M (a stopped knee is a rigid knee, its torque absorbed). A stop
only pushes: a joint whose lambda would pull is released, and a joint that the projection
drives past its limit is added, until the set is consistent.

The stops are the body's physics, for the simulation only: a plan keeps the joint bounds with
its own torques (they are constraints of the optimization, ``pinbal.control.problem``), and a closed
loop that reaches a stop reports the impulse it took.
"""
from __future__ import annotations

from itertools import combinations

import numpy as np

from pinbal.model.body import Body
from pinbal.solvers.errors import ComplementarityInfeasible

TOLERANCE = 1e-12  # on impulses and limit violations, against round-off


class JointStops:
    """The stop projection of one body."""

    def __init__(self, body: Body, dt: float):
        self.dt = dt
        self.lower, self.upper = body.q_lower.copy(), body.q_upper.copy()
        self.lower[0], self.upper[0] = -np.inf, np.inf  # the ankle: see the module docstring

    def crossing(self, q: np.ndarray, v_free: np.ndarray) -> np.ndarray:
        """Side of each joint's stop that the free step crosses: -1 lower, +1 upper, 0 none."""
        q_free = q + self.dt * v_free
        return (q_free > self.upper).astype(int) - (q_free < self.lower)

    def project(self, q: np.ndarray, v_free: np.ndarray, minv: np.ndarray, side: np.ndarray):
        """v+ and the stops' impulses (n,; lambda on the stopped joints, N m s, zero elsewhere),
        starting from the free step's crossing sides ``side``; a joint that the projection drives
        past a limit joins the candidates (at most n rounds)."""
        candidates = side.copy()
        while True:
            v_next, stopped, impulse = self._complementary(q, v_free, minv, candidates)
            joining = self.crossing(q, v_next) * (candidates == 0)
            if not joining.any():
                impulses = np.zeros(len(q))
                impulses[stopped != 0] = impulse
                return v_next, impulses
            candidates = candidates + joining

    def _complementary(self, q, v_free, minv, candidates):
        """The stopped subset of the candidates: the solution of the stops' linear complementarity
        problem with each candidate's side fixed (unique, S M^-1 S' being positive definite), by
        trying every subset, fewest released first: every stopped joint is pushed (not pulled) by
        its stop, and no released one passes the limit on its side."""
        indices = np.flatnonzero(candidates)
        for count in range(len(indices) + 1):
            for subset in combinations(indices, count):
                trial = candidates.copy()
                trial[list(subset)] = 0
                v_next, impulse = self._projection(q, v_free, minv, trial)
                released = np.where(trial == 0, candidates, 0)
                if np.all(trial[trial != 0] * impulse <= TOLERANCE) and not self._past(q, v_next, released).any():
                    return v_next, trial, impulse
        raise ComplementarityInfeasible("joint stops: the stops' complementarity problem has no solution")

    def _past(self, q, v_next, released):
        """Released candidates that the step carries past the limit on their side."""
        q_next = q + self.dt * v_next
        return ((released < 0) & (q_next < self.lower - TOLERANCE)) | ((released > 0) & (q_next > self.upper + TOLERANCE))

    def _projection(self, q, v_free, minv, side):
        stopped = side != 0
        if not stopped.any():
            return v_free, np.empty(0)
        target = np.where(side < 0, self.lower, self.upper)[stopped]
        b = (target - q[stopped]) / self.dt
        minv_s = minv[:, stopped]
        impulse = np.linalg.solve(minv_s[stopped], b - v_free[stopped])
        return v_free + minv_s @ impulse, impulse

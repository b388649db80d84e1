"""Where a push lands: a point p(q) on a moving link, and what a world force f there does to the
joints.

The site is the URDF's ``push`` link, or ``LINK@HEIGHT``: the point (0, 0, HEIGHT) of a moving
link's frame, HEIGHT metres along its z axis from its origin, within the link's extent along z:
from its origin to the farthest of its child joints, its attached frames and twice its centre of
mass (a uniform rod's far end); negative for a link that hangs down (the four-link body's arm).

A force f (world axes) at p gives the generalised forces Q(q) = J(q)^T f, J = dp/dq the site's
linear Jacobian. For revolute joints j <= k on the site's path from the root, with world axes w_j
and origins o_j,

    d^2 p / dq_j dq_k = w_j x (w_k x (p - o_k)),

so dQ/dq [j, k] = f . w_j x (w_k x r_k) = (f x w_j) . J_k, r_k = p - o_k and J_k = w_k x r_k the
Jacobian's column, for j <= k (symmetric), and 0 off the path.
"""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from pinbal.errors import InputError
from pinbal.model.body import Body


def parse_site(text: str) -> tuple[str, float]:
    """'torso@0.5' -> ('torso', 0.5)."""
    link, at, height = text.rpartition("@")
    try:
        value = float(height)
    except ValueError:
        value = math.nan
    if not at or not link or not math.isfinite(value):
        raise InputError(f"site '{text}': give LINK@HEIGHT, a link's name and metres along it (e.g. torso@0.5)")
    return link, value


def link_extent(model: pin.Model, joint: int) -> tuple[float, float]:
    """(lowest, highest) z of the link moved by ``joint``, in its frame (module docstring)."""
    children = [model.jointPlacements[j].translation for j in range(1, model.njoints) if model.parents[j] == joint]
    frames = [frame.placement.translation for frame in model.frames if frame.parentJoint == joint]
    ends = [0.0] + [float(end[2]) for end in children + frames + [2.0 * model.inertias[joint].lever]]
    return min(ends), max(ends)


class Site:
    """A push site of ``body`` (module docstring): ``text`` None for the URDF's push link, else
    LINK@HEIGHT, checked against the body."""

    def __init__(self, body: Body, text: str | None = None):
        self.text = text
        if text is None:
            self.model, self.frame = body.model, body.push_frame
        else:
            self.model = pin.Model(body.model)
            self.frame = self.model.addFrame(_site_frame(self.model, *parse_site(text)))
        self.data = self.model.createData()
        joint = self.model.frames[self.frame].parentJoint
        self.path = [j for j in self.model.supports[joint] if j > 0]  # the joints that move p, root first
        self.columns = [self.model.joints[j].idx_v for j in self.path]
        self.n = body.nq

    def _kinematics(self, q: np.ndarray) -> np.ndarray:
        """Forward kinematics at q and the frame's Jacobian (6, n), world axes at p."""
        jacobian = pin.computeFrameJacobian(self.model, self.data, q, self.frame, pin.LOCAL_WORLD_ALIGNED)
        return jacobian.reshape(6, self.n)

    def position(self, q: np.ndarray) -> np.ndarray:
        """p(q) (3,), world."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.frame].translation.copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """J = dp/dq (3, n), world axes."""
        return self._kinematics(q)[:3].copy()

    def torque(self, q: np.ndarray, force: np.ndarray) -> np.ndarray:
        """Q = J(q)^T f (n,) of the world force f (3,) at the site."""
        return self._kinematics(q)[:3].T @ force

    def torque_jacobian(self, q: np.ndarray, force: np.ndarray) -> np.ndarray:
        """dQ/dq (n, n) of Q = J(q)^T f at fixed f (module docstring)."""
        return self.torque_jacobians(q[None], force[None])[0]

    def torque_jacobians(self, qs: np.ndarray, forces: np.ndarray) -> np.ndarray:
        """dQ/dq (K, n, n) at the configurations qs (K, n), of the forces (K, 3)."""
        kinematics = np.array([self._kinematics(q)[:, self.columns] for q in qs])  # (K, 6, m), the path's
        turned = np.cross(forces[:, None, :], kinematics[:, 3:].transpose(0, 2, 1))  # f x w_j (K, m, 3)
        upper = np.triu(turned @ kinematics[:, :3])  # [j, k] = (f x w_j) . J_k, j <= k
        derivatives = np.zeros((len(qs), self.n, self.n))
        derivatives[np.ix_(range(len(qs)), self.columns, self.columns)] = upper + np.triu(upper, 1).transpose(0, 2, 1)
        return derivatives


def _site_frame(model: pin.Model, link: str, height: float) -> pin.Frame:
    """The frame at (0, 0, height) of ``link``, checked: a moving link, the height along it."""
    if not model.existFrame(link, pin.FrameType.BODY):
        links = [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint > 0]
        raise InputError(f"site '{link}@{height:g}': no link '{link}'; the moving links are {', '.join(links)}")
    parent = model.getFrameId(link, pin.FrameType.BODY)
    frame = model.frames[parent]
    if frame.parentJoint == 0:
        raise InputError(f"site '{link}@{height:g}': {link} does not move (a push there moves no joint)")
    lowest, highest = link_extent(model, frame.parentJoint)
    if not lowest - 1e-12 <= height <= highest + 1e-12:
        raise InputError(f"site '{link}@{height:g}': the height must be within {link}'s extent along its z axis, "
                         f"{lowest:g} to {highest:g} m")
    placement = frame.placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, height]))
    return pin.Frame("pinbal_push_site", frame.parentJoint, parent, placement, pin.FrameType.OP_FRAME)

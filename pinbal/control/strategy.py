"""Strategy labels from a joint-angle trajectory, by one rule (first match wins):

- ``fall``: the closed loop falls (``pinbal.control.simulate.falls``): no balance strategy, whatever its
  joints did while the body went over;
- ``squat``: the body has a knee and, at one instant, the knee is flexed by more than
  SQUAT_ANGLE while the hip is flexed by more than SQUAT_ANGLE (knee > +a, hip < -a);
- ``arm``: the body has a shoulder and the shoulder moves more than ARM_ANGLE from hanging;
- ``hip``: the body has a hip and the ankle counter-rotates: it first moves against the
  direction the push tips the body, by more than COUNTER_ROTATION (the paper's sign of the hip
  strategy: "the ankle initially moves in a positive direction" for a forward push);
- ``ankle``: otherwise (the ankle angle keeps the push's sign and the other joints follow).

The joints are found by their roles (``pinbal.model.body.joint_roles``: the ankle is the joint on the
foot, the others are declared in the URDF), and the angles are in the ``0 -1 0`` sign whatever
the URDF's axes (``pinbal.model.urdf_check``), so the rule means the same on every body.
"""
from __future__ import annotations

import numpy as np

SQUAT_ANGLE = 0.3  # rad
ARM_ANGLE = 1.0  # rad
COUNTER_ROTATION = 0.01  # rad
FALL = "fall"  # the label of a closed loop that falls


def strategy_of(joint_roles: tuple[str, ...], q: np.ndarray, push: float, falls: bool = False) -> str:
    """Label of the trajectory q (T, n) that followed a push (sign = direction); ``joint_roles[i]``
    is the role of q[:, i] ("" for none); ``falls``: the trajectory falls (then ``fall``)."""
    if falls:
        return FALL
    index = {role: i for i, role in enumerate(joint_roles) if role}
    if "knee" in index and "hip" in index:
        knee, hip = q[:, index["knee"]], q[:, index["hip"]]
        if np.any((knee > SQUAT_ANGLE) & (hip < -SQUAT_ANGLE)):
            return "squat"
    if "shoulder" in index and np.max(np.abs(q[:, index["shoulder"]])) > ARM_ANGLE:
        return "arm"
    if "hip" in index and push != 0.0:
        # a forward push (+) tips the body forward, which is a negative ankle angle
        counter = np.max(np.sign(push) * q[:, index["ankle"]])
        if counter > COUNTER_ROTATION:
            return "hip"
    return "ankle"

"""Strategy labels from a joint-angle trajectory, by one rule (first match wins):

- ``squat``: the body has a knee and, at one instant, the knee is flexed by more than
  SQUAT_ANGLE while the hip is flexed by more than SQUAT_ANGLE (knee > +a, hip < -a);
- ``arm``: the body has a shoulder and the shoulder moves more than ARM_ANGLE from hanging;
- ``hip``: the body has a hip and the ankle counter-rotates: it first moves against the
  direction the push tips the body, by more than COUNTER_ROTATION (the paper's sign of the hip
  strategy: "the ankle initially moves in a positive direction" for a forward push);
- ``ankle``: otherwise (the ankle angle keeps the push's sign and the other joints follow).
"""
from __future__ import annotations

import numpy as np

SQUAT_ANGLE = 0.3  # rad
ARM_ANGLE = 1.0  # rad
COUNTER_ROTATION = 0.01  # rad

STRATEGIES = ("ankle", "hip", "squat", "arm")


def strategy_of(joint_names: tuple[str, ...], q: np.ndarray, push: float) -> str:
    """Label of the trajectory q (T, n) that followed a push (sign = direction)."""
    index = {name: i for i, name in enumerate(joint_names)}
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

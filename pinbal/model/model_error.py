"""The body the simulation runs on when it is not the one the controllers were made for.

``--model-error mass=M,length=L`` scales the planning body: every moving link's mass by M, its
length by L (the placements of the joints above the ankle, the links' centres of mass and the
frames on them, the push site's among them), and so its rotational inertia by M L^2. The foot, its
sole and the ankle's height stay: the ground is the same. ``--true-body URDF`` gives the true body
itself, which must have the planning body's joints (names, in order).
"""
from __future__ import annotations

import dataclasses
import math

import pinocchio as pin

from pinbal.errors import InputError
from pinbal.model.body import Body

SCALES = ("mass", "length")


def parse_model_error(text: str) -> dict[str, float]:
    """'mass=1.1,length=0.95' -> {"mass": 1.1, "length": 0.95}; each scale positive and finite."""
    scales = {}
    for item in (part.strip() for part in text.split(",") if part.strip()):
        name, _, value = item.partition("=")
        name = name.strip()
        if name not in SCALES or not value:
            raise InputError(f"model error '{item}': use {' and '.join(f'{s}=FACTOR' for s in SCALES)}, "
                             "e.g. mass=1.1,length=0.95")
        try:
            factor = float(value)
        except ValueError:
            factor = math.nan
        if not (math.isfinite(factor) and factor > 0.0):
            raise InputError(f"model error {name}={value}: the factor must be a positive number")
        scales[name] = factor
    return scales


def scaled_body(body: Body, mass: float = 1.0, length: float = 1.0) -> Body:
    """``body`` with its moving links' masses scaled by ``mass`` and their lengths by ``length``
    (module docstring)."""
    model = pin.Model(body.model)
    for joint in range(1, model.njoints):
        inertia = model.inertias[joint]
        model.inertias[joint] = pin.Inertia(inertia.mass * mass, inertia.lever * length,
                                            inertia.inertia * mass * length**2)
        if joint > 1:  # the ankle's placement is the foot's: it stays
            placement = model.jointPlacements[joint]
            model.jointPlacements[joint] = pin.SE3(placement.rotation, placement.translation * length)
    for index in range(model.nframes):
        frame = model.frames[index]
        if frame.parentJoint > 0:
            frame.placement = pin.SE3(frame.placement.rotation, frame.placement.translation * length)
            model.frames[index] = frame
    name = f"{body.name} (mass x{mass:g}, length x{length:g})"
    return dataclasses.replace(body, name=name, model=model, total_mass=body.total_mass * mass)


def check_same_joints(model_body: Body, true_body: Body) -> None:
    """Raise InputError unless the true body has the planning body's joints, by name and order."""
    if true_body.joint_names != model_body.joint_names:
        raise InputError(f"the true body {true_body.name} has the joints {list(true_body.joint_names)}, the planning "
                         f"body {model_body.name} {list(model_body.joint_names)}: they must be the same")


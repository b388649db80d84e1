"""Your own body: a two-link chain written as a URDF, pushed, balanced by box-DDP and by the LQR.

    python examples/own_body.py [FOLDER]     (FOLDER: where to write the URDF; default a temporary one)

pinbal's URDF conventions, in short: the root link is the 'foot', with a box collision whose
x-extent is the foot; a link 'push' on a fixed joint marks the push site; every other joint is
revolute about 0 -1 0, with its angle limits and effort (torque) limit; every link a joint moves
has an <inertial>. All of them, with the axis rule and the joint roles: docs/your-own-body.md
(in short: README.md, section Conventions), and the comments of the body that ``pinbal template``
prints.
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import pinbal

PUSH = 15.0  # N s, forward

URDF = """<?xml version="1.0"?>
<robot name="leg_and_torso">
  <link name="foot">
    <collision><origin xyz="0 0 -0.02"/><geometry><box size="0.2 0.1 0.04"/></geometry></collision>
  </link>
  <joint name="ankle" type="revolute">
    <parent link="foot"/><child link="leg"/><axis xyz="0 -1 0"/>
    <limit lower="-0.5" upper="0.5" effort="70" velocity="100"/>
  </joint>
  <link name="leg">
    <inertial><origin xyz="0 0 0.45"/><mass value="25"/>
      <inertia ixx="1.69" ixy="0" ixz="0" iyy="1.69" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="hip" type="revolute">
    <parent link="leg"/><child link="torso"/><origin xyz="0 0 0.9"/><axis xyz="0 -1 0"/>
    <limit lower="-1.5" upper="0.1" effort="500" velocity="100"/>
  </joint>
  <link name="torso">
    <inertial><origin xyz="0 0 0.4"/><mass value="45"/>
      <inertia ixx="2.4" ixy="0" ixz="0" iyy="2.4" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="push_site" type="fixed"><parent link="torso"/><child link="push"/><origin xyz="0 0 0.4"/></joint>
  <link name="push"/>
</robot>
"""


def main(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    urdf = folder / "leg_and_torso.urdf"
    urdf.write_text(URDF)
    body = pinbal.load_body(urdf)
    print(f"{body.name}: joints {', '.join(body.joint_names)}, foot {body.foot_length:.2f} m, "
          f"torque limits {body.tau_limit.tolist()} N m")
    for controller in ("lqr", "ddp"):
        summary = pinbal.run_push(body, PUSH, controller).summary
        verdict = ("FALLS (its cost is not comparable)" if summary.falls
                   else f"balances, {summary.strategy} strategy, cost {summary.cost:.4f}")
        print(f"{controller}: push {PUSH:+g} N s {verdict}")


if __name__ == "__main__":
    if len(sys.argv) > 1:
        main(Path(sys.argv[1]))
    else:
        with tempfile.TemporaryDirectory() as temporary:
            main(Path(temporary))

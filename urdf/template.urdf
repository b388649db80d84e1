<?xml version="1.0"?>
<!-- A template for a body of your own: write it with `pinbal template > body.urdf`, edit it, and
     give its path to `pinbal solve` as the body (XML comments cannot hold the option's two dashes).
     As printed it is a three-link body (shank, thigh, trunk: 70 kg, 1.8 m) that loads and solves.

     pinbal's conventions (pinbal/urdf_check.py checks them; a breach is one line naming the fix):
     - the root link is named "foot", stands still on the ground, and has a <collision> box whose
       x size is the foot length (the centre of pressure must stay on it);
     - every other joint is revolute, in the sagittal (x-z) plane: <axis xyz="0 -1 0"/>, so that a
       forward (+x) push gives a negative ankle angle and hip flexion is negative. "0 1 0" is
       accepted too: pinbal then reports that joint's angle, velocity and torque with the sign
       flipped (and reads its limits flipped), as if the file said "0 -1 0";
     - every revolute joint has <limit lower upper effort>: angles in radians (beyond +-2 pi is
       refused as degrees), effort the torque bound in N m; velocity= may be left out (unused);
     - every link that a joint moves has an <inertial> with positive mass and inertia;
     - a link named "push" hangs on a fixed joint from a moving link: the push acts there;
     - the joint on the foot is the ankle; the strategy labels (ankle, hip, squat, arm) need the
       roles of the others: <pinbal role="knee"/>, "hip" or "shoulder" inside the joint (a joint
       named exactly knee, hip or shoulder has that role without it).
     Angles are 0 with the body upright; <origin> places each joint on its parent link. -->
<robot name="my_body">
  <material name="foot_black"><color rgba="0.05 0.05 0.05 1"/></material>
  <material name="leg_blue"><color rgba="0.15 0.35 0.85 1"/></material>
  <material name="trunk_orange"><color rgba="0.9 0.45 0.1 1"/></material>

  <link name="foot">
    <visual>
      <origin xyz="0 0 -0.02"/>
      <geometry><box size="0.2 0.1 0.04"/></geometry>
      <material name="foot_black"/>
    </visual>
    <collision>  <!-- the foot length: 0.2 m, centred under the ankle -->
      <origin xyz="0 0 -0.02"/>
      <geometry><box size="0.2 0.1 0.04"/></geometry>
    </collision>
  </link>

  <joint name="ankle" type="revolute">  <!-- on the foot: the ankle, whatever its name -->
    <parent link="foot"/>
    <child link="shank"/>
    <origin xyz="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.4" upper="0.8" effort="70"/>  <!-- rad, rad, N m -->
  </joint>
  <!-- a thin rod: centre of mass mid-length, I = m L^2 / 12 = 8 * 0.45^2 / 12 -->
  <link name="shank">
    <inertial>
      <origin xyz="0 0 0.225"/>
      <mass value="8"/>
      <inertia ixx="0.135" ixy="0" ixz="0" iyy="0.135" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.225"/>
      <geometry><cylinder radius="0.04" length="0.45"/></geometry>
      <material name="leg_blue"/>
    </visual>
  </link>

  <joint name="knee" type="revolute">
    <pinbal role="knee"/>  <!-- the joint's role in the strategy rule -->
    <parent link="shank"/>
    <child link="thigh"/>
    <origin xyz="0 0 0.45"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.01" upper="2.3" effort="400"/>  <!-- knee flexion is positive -->
  </joint>
  <!-- I = 16 * 0.45^2 / 12 -->
  <link name="thigh">
    <inertial>
      <origin xyz="0 0 0.225"/>
      <mass value="16"/>
      <inertia ixx="0.27" ixy="0" ixz="0" iyy="0.27" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.225"/>
      <geometry><cylinder radius="0.05" length="0.45"/></geometry>
      <material name="leg_blue"/>
    </visual>
  </link>

  <joint name="hip" type="revolute">
    <pinbal role="hip"/>
    <parent link="thigh"/>
    <child link="trunk"/>
    <origin xyz="0 0 0.45"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5" upper="0.1" effort="400"/>  <!-- hip flexion is negative -->
  </joint>
  <!-- trunk, arms and head as one 0.9 m rod: I = 46 * 0.9^2 / 12 -->
  <link name="trunk">
    <inertial>
      <origin xyz="0 0 0.45"/>
      <mass value="46"/>
      <inertia ixx="3.105" ixy="0" ixz="0" iyy="3.105" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.45"/>
      <geometry><cylinder radius="0.07" length="0.9"/></geometry>
      <material name="trunk_orange"/>
    </visual>
  </link>

  <!-- the push site: on the trunk, 0.3 m above the hip (1.2 m above the ankle) -->
  <joint name="push_site" type="fixed">
    <parent link="trunk"/>
    <child link="push"/>
    <origin xyz="0 0 0.3"/>
  </joint>
  <link name="push"/>
</robot>

<?xml version="1.0"?>
<!-- Atkeson & Stephens 2007, four-link model: calf and thigh 0.5 m, 17.5 kg; torso 1 m, 26.25 kg;
     arm 1 m, 8.75 kg hanging from the shoulder at the top of the torso; all thin rods, 0.2 m symmetric
     foot. Joint axes are 0 -1 0: knee flexion positive, hip flexion negative, arm raised forward positive.
     All angles 0 = upright with the arm hanging down. -->
<robot name="four_link">
  <material name="foot_black"><color rgba="0.05 0.05 0.05 1"/></material>
  <material name="leg_blue"><color rgba="0.15 0.35 0.85 1"/></material>
  <material name="torso_orange"><color rgba="0.9 0.45 0.1 1"/></material>
  <material name="arm_green"><color rgba="0.1 0.65 0.3 1"/></material>

  <link name="foot">
    <visual>
      <origin xyz="0 0 -0.02"/>
      <geometry><box size="0.2 0.1 0.04"/></geometry>
      <material name="foot_black"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.02"/>
      <geometry><box size="0.2 0.1 0.04"/></geometry>
    </collision>
  </link>

  <joint name="ankle" type="revolute">
    <parent link="foot"/>
    <child link="calf"/>
    <origin xyz="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.4" upper="0.8" effort="70" velocity="100"/>
  </joint>
  <!-- thin rod: I = m L^2 / 12 = 17.5 * 0.25 / 12 about the centre -->
  <link name="calf">
    <inertial>
      <origin xyz="0 0 0.25"/>
      <mass value="17.5"/>
      <inertia ixx="0.3645833333333333" ixy="0" ixz="0" iyy="0.3645833333333333" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.25"/>
      <geometry><cylinder radius="0.04" length="0.5"/></geometry>
      <material name="leg_blue"/>
    </visual>
  </link>

  <joint name="knee" type="revolute">
    <pinbal role="knee"/>  <!-- the role in the strategy rule -->
    <parent link="calf"/>
    <child link="thigh"/>
    <origin xyz="0 0 0.5"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.01" upper="2.5" effort="500" velocity="100"/>
  </joint>
  <link name="thigh">
    <inertial>
      <origin xyz="0 0 0.25"/>
      <mass value="17.5"/>
      <inertia ixx="0.3645833333333333" ixy="0" ixz="0" iyy="0.3645833333333333" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.25"/>
      <geometry><cylinder radius="0.04" length="0.5"/></geometry>
      <material name="leg_blue"/>
    </visual>
  </link>

  <joint name="hip" type="revolute">
    <pinbal role="hip"/>
    <parent link="thigh"/>
    <child link="torso"/>
    <origin xyz="0 0 0.5"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5" upper="0.1" effort="500" velocity="100"/>
  </joint>
  <!-- thin rod: I = 26.25 / 12 -->
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.5"/>
      <mass value="26.25"/>
      <inertia ixx="2.1875" ixy="0" ixz="0" iyy="2.1875" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.5"/>
      <geometry><cylinder radius="0.04" length="1.0"/></geometry>
      <material name="torso_orange"/>
    </visual>
  </link>

  <joint name="shoulder" type="revolute">
    <pinbal role="shoulder"/>
    <parent link="torso"/>
    <child link="arm"/>
    <origin xyz="0 0 1.0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5" upper="2.5" effort="250" velocity="100"/>
  </joint>
  <!-- the arm hangs down from the shoulder; thin rod: I = 8.75 / 12 -->
  <link name="arm">
    <inertial>
      <origin xyz="0 0 -0.5"/>
      <mass value="8.75"/>
      <inertia ixx="0.7291666666666666" ixy="0" ixz="0" iyy="0.7291666666666666" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.5"/>
      <geometry><cylinder radius="0.03" length="1.0"/></geometry>
      <material name="arm_green"/>
    </visual>
  </link>

  <!-- the push: mid-torso, 1.5 m above the ankle -->
  <joint name="push_site" type="fixed">
    <parent link="torso"/>
    <child link="push"/>
    <origin xyz="0 0 0.5"/>
  </joint>
  <link name="push"/>
</robot>

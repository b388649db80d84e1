<?xml version="1.0"?>
<!-- Atkeson & Stephens 2007, two-link model: leg and torso, each a 1 m, 35 kg thin rod, on a 0.2 m
     symmetric foot. Joint axes are 0 -1 0: a forward push gives a negative ankle angle, hip flexion is
     negative (-1.5 < hip < 0.1). -->
<robot name="two_link">
  <material name="foot_black"><color rgba="0.05 0.05 0.05 1"/></material>
  <material name="leg_blue"><color rgba="0.15 0.35 0.85 1"/></material>
  <material name="torso_orange"><color rgba="0.9 0.45 0.1 1"/></material>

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
    <child link="leg"/>
    <origin xyz="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.4" upper="0.8" effort="70" velocity="100"/>
  </joint>
  <!-- thin rod: I = m L^2 / 12 = 35 / 12 about the centre -->
  <link name="leg">
    <inertial>
      <origin xyz="0 0 0.5"/>
      <mass value="35"/>
      <inertia ixx="2.9166666666666665" ixy="0" ixz="0" iyy="2.9166666666666665" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.5"/>
      <geometry><cylinder radius="0.04" length="1.0"/></geometry>
      <material name="leg_blue"/>
    </visual>
  </link>

  <joint name="hip" type="revolute">
    <pinbal role="hip"/>  <!-- the role in the strategy rule -->
    <parent link="leg"/>
    <child link="torso"/>
    <origin xyz="0 0 1.0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5" upper="0.1" effort="500" velocity="100"/>
  </joint>
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.5"/>
      <mass value="35"/>
      <inertia ixx="2.9166666666666665" ixy="0" ixz="0" iyy="2.9166666666666665" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.5"/>
      <geometry><cylinder radius="0.04" length="1.0"/></geometry>
      <material name="torso_orange"/>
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

<?xml version="1.0"?>
<!-- Atkeson & Stephens 2007, one-link model: a 2 m, 70 kg thin rod on a 0.2 m symmetric foot.
     Joint axes are 0 -1 0: a positive angle leans backward, a forward push gives a negative ankle angle. -->
<robot name="one_link">
  <material name="foot_black"><color rgba="0.05 0.05 0.05 1"/></material>
  <material name="body_blue"><color rgba="0.15 0.35 0.85 1"/></material>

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
    <child link="body"/>
    <origin xyz="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.4" upper="0.8" effort="70" velocity="100"/>
  </joint>
  <!-- thin rod: I = m L^2 / 12 = 70 * 4 / 12 about the centre -->
  <link name="body">
    <inertial>
      <origin xyz="0 0 1.0"/>
      <mass value="70"/>
      <inertia ixx="23.333333333333332" ixy="0" ixz="0" iyy="23.333333333333332" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 1.0"/>
      <geometry><cylinder radius="0.04" length="2.0"/></geometry>
      <material name="body_blue"/>
    </visual>
  </link>

  <joint name="push_site" type="fixed">
    <parent link="body"/>
    <child link="push"/>
    <origin xyz="0 0 1.5"/>
  </joint>
  <link name="push"/>
</robot>

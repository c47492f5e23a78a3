<?xml version="1.0"?>
<!--
  Planar 2-link arm of Wang & Sun, "Constrained Manipulator Force Position Hybrid Control Based on
  Fuzzy Neural Network", section 4: point masses m1 = m2 = 1 kg at the distal end of links of
  length l1 = l2 = 1 m, joints about +z, motion in the x-y plane, angles measured from +x.
  The inertia tensors are zero: the printed M0 and G0 are exactly this point-mass model.
  Visual geometry (thin cylinders, small spheres) carries no inertia. See README.md.
-->
<robot name="paper_2link">
  <material name="base_grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="link_blue"><color rgba="0.20 0.45 0.80 1"/></material>
  <material name="link_orange"><color rgba="0.90 0.50 0.15 1"/></material>
  <material name="mass_dark"><color rgba="0.15 0.15 0.15 1"/></material>

  <link name="base">
    <visual>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.1"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1000" velocity="100"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="1 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="1.0"/></geometry>
      <material name="link_blue"/>
    </visual>
    <visual>
      <origin xyz="1 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="mass_dark"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1000" velocity="100"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="1 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0.001" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.025" length="1.0"/></geometry>
      <material name="link_orange"/>
    </visual>
  </link>

  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>

  <link name="tip">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="mass_dark"/>
    </visual>
  </link>
</robot>

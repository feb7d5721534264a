<?xml version="1.0"?>
<!-- exported by faom from box_01 (box template); lengths in metres -->
<robot name="box_01">
  <link name="base_link">
    <inertial>
      <origin xyz="0.00155358469 -9.21571847e-18 -0.015898811" rpy="0 0 0"/>
      <mass value="0.230487807"/>
      <inertia ixx="0.000765408223" ixy="-2.59041949e-18" ixz="7.56513208e-06" iyy="0.00127295673" iyz="-5.55244986e-19" izz="0.00173610269"/>
    </inertial>
    <visual name="base_link">
      <geometry><mesh filename="meshes/base_link/base_link.obj"/></geometry>
    </visual>
    <collision name="base_link_0">
      <geometry><mesh filename="collision/base_link_0.obj"/></geometry>
    </collision>
    <collision name="base_link_1">
      <geometry><mesh filename="collision/base_link_1.obj"/></geometry>
    </collision>
    <collision name="base_link_2">
      <geometry><mesh filename="collision/base_link_2.obj"/></geometry>
    </collision>
    <collision name="base_link_3">
      <geometry><mesh filename="collision/base_link_3.obj"/></geometry>
    </collision>
    <collision name="base_link_4">
      <geometry><mesh filename="collision/base_link_4.obj"/></geometry>
    </collision>
    <collision name="base_link_5">
      <geometry><mesh filename="collision/base_link_5.obj"/></geometry>
    </collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.105300436 9.47595735e-13 0.003917959" rpy="0 0 0"/>
      <mass value="0.115897179"/>
      <inertia ixx="0.000185505076" ixy="-1.0835755e-14" ixz="5.65125236e-07" iyy="0.000421705639" iyz="5.55352933e-16" izz="0.000605818382"/>
    </inertial>
    <visual name="link1">
      <geometry><mesh filename="meshes/link1/link1.obj"/></geometry>
    </visual>
    <collision name="link1_0">
      <geometry><mesh filename="collision/link1_0.obj"/></geometry>
    </collision>
    <collision name="link1_1">
      <geometry><mesh filename="collision/link1_1.obj"/></geometry>
    </collision>
  </link>
  <joint name="lid_hinge" type="revolute">
    <origin xyz="-0.10275208 0 0.0365042902" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="1.91986218" effort="100" velocity="10"/>
  </joint>
</robot>

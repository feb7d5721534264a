<?xml version="1.0"?>
<!-- exported by faom from stapler_01 (stapler template); lengths in metres -->
<robot name="stapler_01">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.00215281351 -1.37485854e-13 -0.0158648562" rpy="0 0 0"/>
      <mass value="0.0239895027"/>
      <inertia ixx="3.13114549e-06" ixy="-1.06857456e-15" ixz="6.77537583e-07" iyy="4.7830175e-05" iyz="3.63679234e-17" izz="5.03901122e-05"/>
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
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.0625172253 1.60712908e-12 0.00568870508" rpy="0 0 0"/>
      <mass value="0.0472189968"/>
      <inertia ixx="5.68807737e-06" ixy="-7.48556485e-15" ixz="1.41630865e-06" iyy="6.79839837e-05" iyz="-4.51432232e-16" izz="6.82227391e-05"/>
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
    <collision name="link1_2">
      <geometry><mesh filename="collision/link1_2.obj"/></geometry>
    </collision>
  </link>
  <joint name="arm_hinge" type="revolute">
    <origin xyz="-0.0615015981 0 -0.00164996228" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="1.30899694" effort="100" velocity="10"/>
  </joint>
</robot>

<?xml version="1.0"?>
<!-- exported by faom from drawer_01 (drawer template); lengths in metres -->
<robot name="drawer_01">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.0177582341 1.1980434e-17 0.00183975875" rpy="0 0 0"/>
      <mass value="0.557562956"/>
      <inertia ixx="0.00435457218" ixy="2.80000637e-19" ixz="8.94178085e-07" iyy="0.0032071724" iyz="-5.14609739e-19" izz="0.00543034047"/>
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
    <collision name="base_link_6">
      <geometry><mesh filename="collision/base_link_6.obj"/></geometry>
    </collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="-0.0783375769 -1.30589279e-13 -0.0124417512" rpy="0 0 0"/>
      <mass value="0.260964257"/>
      <inertia ixx="0.00148854635" ixy="2.32217753e-15" ixz="-7.57263054e-05" iyy="0.00158281137" iyz="1.76771692e-15" izz="0.00262698742"/>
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
    <collision name="link1_3">
      <geometry><mesh filename="collision/link1_3.obj"/></geometry>
    </collision>
    <collision name="link1_4">
      <geometry><mesh filename="collision/link1_4.obj"/></geometry>
    </collision>
    <collision name="link1_5">
      <geometry><mesh filename="collision/link1_5.obj"/></geometry>
    </collision>
    <collision name="link1_6">
      <geometry><mesh filename="collision/link1_6.obj"/></geometry>
    </collision>
  </link>
  <joint name="drawer1_slide" type="prismatic">
    <origin xyz="0.0922499992 0 0.00199999997" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="1 -0 6.123234e-17"/>
    <limit lower="0" upper="0.13475" effort="100" velocity="10"/>
  </joint>
</robot>

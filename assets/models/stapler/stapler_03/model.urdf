<?xml version="1.0"?>
<!-- exported by faom from stapler_03 (stapler template); lengths in metres -->
<robot name="stapler_03">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.0015474667 -2.71050543e-19 -0.0186562412" rpy="0 0 0"/>
      <mass value="0.0396338979"/>
      <inertia ixx="7.0502679e-06" ixy="7.75481824e-22" ixz="8.85450373e-07" iyy="0.000100886385" iyz="1.93870456e-22" izz="0.000106900264"/>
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
      <origin xyz="0.0713918118 5.29912762e-12 0.00780709327" rpy="0 0 0"/>
      <mass value="0.0714747825"/>
      <inertia ixx="1.16804595e-05" ixy="-3.50701361e-14" ixz="3.36222165e-06" iyy="0.000131363809" iyz="6.90684342e-17" izz="0.000131506448"/>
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
  </link>
  <joint name="arm_hinge" type="revolute">
    <origin xyz="-0.0714986714 0 -0.00325377" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="1.48352986" effort="100" velocity="10"/>
  </joint>
</robot>

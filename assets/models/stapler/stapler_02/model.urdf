<?xml version="1.0"?>
<!-- exported by faom from stapler_02 (stapler template); lengths in metres -->
<robot name="stapler_02">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.00236355756 6.28907623e-13 -0.013447712" rpy="0 0 0"/>
      <mass value="0.0165040958"/>
      <inertia ixx="1.65603359e-06" ixy="-1.14883731e-16" ixz="4.8751522e-07" iyy="2.10022062e-05" iyz="-1.37183467e-17" izz="2.21823515e-05"/>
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
      <origin xyz="0.0486899586 -3.21740797e-12 0.00392877758" rpy="0 0 0"/>
      <mass value="0.0275126463"/>
      <inertia ixx="2.39520268e-06" ixy="2.1858436e-15" ixz="4.29519376e-07" iyy="2.52955706e-05" iyz="8.67254389e-16" izz="2.54067364e-05"/>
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
  </link>
  <joint name="arm_hinge" type="revolute">
    <origin xyz="-0.0465006015 0 0.000522837007" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="1.13446401" effort="100" velocity="10"/>
  </joint>
</robot>

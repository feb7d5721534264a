<?xml version="1.0"?>
<!-- exported by faom from drawer_02 (drawer template); lengths in metres -->
<robot name="drawer_02">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.0187194492 -2.493665e-18 0.00183143535" rpy="0 0 0"/>
      <mass value="1.22764441"/>
      <inertia ixx="0.015283175" ixy="3.92910791e-19" ixz="2.27008524e-06" iyy="0.0146280244" iyz="-7.10134556e-19" izz="0.0120893109"/>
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
    <collision name="base_link_7">
      <geometry><mesh filename="collision/base_link_7.obj"/></geometry>
    </collision>
    <collision name="base_link_8">
      <geometry><mesh filename="collision/base_link_8.obj"/></geometry>
    </collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="-0.0889839608 1.30273464e-13 -0.0118465147" rpy="0 0 0"/>
      <mass value="0.217933228"/>
      <inertia ixx="0.000985822275" ixy="-2.23698667e-15" ixz="-5.85408899e-05" iyy="0.00143585716" iyz="-1.15995522e-15" izz="0.00218631449"/>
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
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="-0.0889839488 1.27059591e-13 -0.0118464953" rpy="0 0 0"/>
      <mass value="0.2179331"/>
      <inertia ixx="0.00098582189" ixy="-2.18151847e-15" ixz="-5.85408252e-05" iyy="0.00143585663" iyz="-1.17728538e-15" izz="0.0021863137"/>
    </inertial>
    <visual name="link2">
      <geometry><mesh filename="meshes/link2/link2.obj"/></geometry>
    </visual>
    <collision name="link2_0">
      <geometry><mesh filename="collision/link2_0.obj"/></geometry>
    </collision>
    <collision name="link2_1">
      <geometry><mesh filename="collision/link2_1.obj"/></geometry>
    </collision>
    <collision name="link2_2">
      <geometry><mesh filename="collision/link2_2.obj"/></geometry>
    </collision>
    <collision name="link2_3">
      <geometry><mesh filename="collision/link2_3.obj"/></geometry>
    </collision>
    <collision name="link2_4">
      <geometry><mesh filename="collision/link2_4.obj"/></geometry>
    </collision>
    <collision name="link2_5">
      <geometry><mesh filename="collision/link2_5.obj"/></geometry>
    </collision>
    <collision name="link2_6">
      <geometry><mesh filename="collision/link2_6.obj"/></geometry>
    </collision>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="-0.0889839502 1.23664669e-13 -0.0118464971" rpy="0 0 0"/>
      <mass value="0.217933101"/>
      <inertia ixx="0.000985821907" ixy="-2.12297502e-15" ixz="-5.85408118e-05" iyy="0.00143585664" iyz="-1.19504029e-15" izz="0.00218631371"/>
    </inertial>
    <visual name="link3">
      <geometry><mesh filename="meshes/link3/link3.obj"/></geometry>
    </visual>
    <collision name="link3_0">
      <geometry><mesh filename="collision/link3_0.obj"/></geometry>
    </collision>
    <collision name="link3_1">
      <geometry><mesh filename="collision/link3_1.obj"/></geometry>
    </collision>
    <collision name="link3_2">
      <geometry><mesh filename="collision/link3_2.obj"/></geometry>
    </collision>
    <collision name="link3_3">
      <geometry><mesh filename="collision/link3_3.obj"/></geometry>
    </collision>
    <collision name="link3_4">
      <geometry><mesh filename="collision/link3_4.obj"/></geometry>
    </collision>
    <collision name="link3_5">
      <geometry><mesh filename="collision/link3_5.obj"/></geometry>
    </collision>
    <collision name="link3_6">
      <geometry><mesh filename="collision/link3_6.obj"/></geometry>
    </collision>
  </link>
  <joint name="drawer3_slide" type="prismatic">
    <origin xyz="0.102250003 0 0.0860000007" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.14875" effort="100" velocity="10"/>
  </joint>
  <joint name="drawer2_slide" type="prismatic">
    <origin xyz="0.102250003 0 0.00200000072" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link2"/>
    <axis xyz="1 -0 6.123234e-17"/>
    <limit lower="0" upper="0.14875" effort="100" velocity="10"/>
  </joint>
  <joint name="drawer1_slide" type="prismatic">
    <origin xyz="0.102250003 0 -0.0819999993" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link3"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.14875" effort="100" velocity="10"/>
  </joint>
</robot>

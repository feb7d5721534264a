<?xml version="1.0"?>
<!-- exported by faom from box_02 (box template); lengths in metres -->
<robot name="box_02">
  <link name="base_link">
    <inertial>
      <origin xyz="0.0012363565 3.90312782e-18 -0.0136371164" rpy="0 0 0"/>
      <mass value="0.0974580581"/>
      <inertia ixx="0.000212349883" ixy="-5.13885956e-19" ixz="3.34907124e-06" iyy="0.000216365615" iyz="-1.6936523e-19" izz="0.000357070716"/>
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
    <collision name="base_link_9">
      <geometry><mesh filename="collision/base_link_9.obj"/></geometry>
    </collision>
    <collision name="base_link_10">
      <geometry><mesh filename="collision/base_link_10.obj"/></geometry>
    </collision>
    <collision name="base_link_11">
      <geometry><mesh filename="collision/base_link_11.obj"/></geometry>
    </collision>
    <collision name="base_link_12">
      <geometry><mesh filename="collision/base_link_12.obj"/></geometry>
    </collision>
    <collision name="base_link_13">
      <geometry><mesh filename="collision/base_link_13.obj"/></geometry>
    </collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.0653349484 -9.85581733e-12 0.00486178395" rpy="0 0 0"/>
      <mass value="0.0759806935"/>
      <inertia ixx="8.86862842e-05" ixy="4.72662131e-14" ixz="3.61867642e-07" iyy="0.000104994813" iyz="-1.66595132e-15" izz="0.000192239847"/>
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
  <joint name="lid_hinge" type="revolute">
    <origin xyz="-0.0627530256 0 0.0255029095" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="1.74532925" effort="100" velocity="10"/>
  </joint>
</robot>

<?xml version="1.0"?>
<!-- exported by faom from box_02 (box template); lengths in metres -->
<robot name="box_02">
  <link name="base_link">
    <inertial>
      <origin xyz="0.0012363565031656486 6.145058567276422e-13 -0.013637116397345253" rpy="0.0 -0.0 0.0"/>
      <mass value="0.09745805806792551"/>
      <inertia ixx="0.0002123498833752139" ixy="3.5044057130516473e-15" ixz="3.349071217530414e-06" iyy="0.00021636561508024536" iyz="-2.107278209416111e-15" izz="0.0003570707160525585"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/base_link/base_link.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/base_link_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_3.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_4.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_5.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_6.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_7.obj"/></geometry></collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.0653325369544098 -4.463609711881367e-12 0.004861209448736343" rpy="0.0 -0.0 0.0"/>
      <mass value="0.07598069349411687"/>
      <inertia ixx="8.868628417010812e-05" ixy="2.1270429181045205e-14" ixz="3.6186764026389143e-07" iyy="0.00010499481297767782" iyz="-8.629577767083829e-16" izz="0.0001922398464503162"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link1/link1.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link1_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_1.obj"/></geometry></collision>
  </link>
  <joint name="lid_hinge" type="revolute">
    <origin xyz="-0.0627506142 0.0 0.025503484" rpy="0.0 -0.0 0.0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="0.0" upper="1.7453292519943295" effort="100" velocity="10"/>
  </joint>
</robot>

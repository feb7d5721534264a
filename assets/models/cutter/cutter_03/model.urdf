<?xml version="1.0"?>
<!-- exported by faom from cutter_03 (cutter template); lengths in metres -->
<robot name="cutter_03">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.00349587541 -1.23954592e-12 -0.00350414324" rpy="0 0 0"/>
      <mass value="0.0285561229"/>
      <inertia ixx="2.28888599e-06" ixy="1.58714617e-15" ixz="-2.08790577e-08" iyy="6.68952761e-05" iyz="3.91771275e-16" izz="6.78941775e-05"/>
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
      <origin xyz="0.0473486044 2.16380191e-14 0.00362869751" rpy="0 0 0"/>
      <mass value="0.00164826445"/>
      <inertia ixx="7.03912414e-08" ixy="-4.5975167e-19" ixz="5.72781294e-08" iyy="1.94116214e-06" iyz="-3.5983432e-19" izz="1.88067797e-06"/>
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
  <joint name="blade_slide" type="prismatic">
    <origin xyz="-0.085 0 -0.00345000019" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="1 0 6.123234e-17"/>
    <limit lower="0" upper="0.0615" effort="100" velocity="10"/>
  </joint>
</robot>

<?xml version="1.0"?>
<!-- exported by faom from cutter_02 (cutter template); lengths in metres -->
<robot name="cutter_02">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.00490944066 5.35952698e-13 -0.00346896877" rpy="0 0 0"/>
      <mass value="0.0069422414"/>
      <inertia ixx="2.29991982e-07" ixy="-1.20419126e-16" ixz="-2.7530651e-10" iyy="9.22060514e-06" iyz="8.59483651e-18" izz="9.3394579e-06"/>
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
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.0398763313 -3.36425853e-13 0.00355733608" rpy="0 0 0"/>
      <mass value="0.00123342447"/>
      <inertia ixx="3.49792437e-08" ixy="8.72030168e-19" ixz="8.4314919e-09" iyy="5.6002672e-07" iyz="3.16088872e-18" izz="5.34477508e-07"/>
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
    <origin xyz="-0.065 0 -0.0034499997" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="1 0 6.123234e-17"/>
    <limit lower="0" upper="0.0415" effort="100" velocity="10"/>
  </joint>
</robot>

<?xml version="1.0"?>
<!-- exported by faom from box_03 (box template); lengths in metres -->
<robot name="box_03">
  <link name="base_link">
    <inertial>
      <origin xyz="0.00167299949 -2.65629532e-17 -0.0186281583" rpy="0 0 0"/>
      <mass value="0.332009258"/>
      <inertia ixx="0.00153578035" ixy="1.68310575e-18" ixz="1.14658756e-05" iyy="0.00268210587" iyz="7.40326648e-19" izz="0.00352308879"/>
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
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.125193142 4.15641263e-13 0.00393627724" rpy="0 0 0"/>
      <mass value="0.157928735"/>
      <inertia ixx="0.000331087914" ixy="-7.52184582e-15" ixz="6.77706376e-07" iyy="0.000814671121" iyz="4.68489043e-16" izz="0.00114392124"/>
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
    <origin xyz="-0.122741922 0 0.0465066665" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="2.00712864" effort="100" velocity="10"/>
  </joint>
</robot>

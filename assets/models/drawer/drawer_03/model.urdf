<?xml version="1.0"?>
<!-- exported by faom from drawer_03 (drawer template); lengths in metres -->
<robot name="drawer_03">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.0180601333 2.20178451e-17 0.00189782038" rpy="0 0 0"/>
      <mass value="1.64139916"/>
      <inertia ixx="0.025021342" ixy="-1.7968567e-19" ixz="1.8130427e-06" iyy="0.0171477816" iyz="1.92021081e-18" izz="0.0258898481"/>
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
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="-0.097929126 2.56107987e-13 -0.0120290602" rpy="0 0 0"/>
      <mass value="0.278379024"/>
      <inertia ixx="0.00246360223" ixy="-7.75631389e-15" ixz="-7.94604821e-05" iyy="0.00206503406" iyz="-5.29433487e-16" izz="0.00435831806"/>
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
      <origin xyz="-0.0979291039 -4.00741994e-14 -0.0120290499" rpy="0 0 0"/>
      <mass value="0.278378803"/>
      <inertia ixx="0.00246360076" ixy="-2.33915045e-16" ixz="-7.94604704e-05" iyy="0.00206503305" iyz="2.86059999e-15" izz="0.00435831566"/>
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
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="-0.0979291066 -5.03247265e-13 -0.0120290487" rpy="0 0 0"/>
      <mass value="0.278378789"/>
      <inertia ixx="0.00246360061" ixy="1.3451648e-14" ixz="-7.94604338e-05" iyy="0.00206503289" iyz="3.9671165e-15" izz="0.0043583154"/>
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
  </link>
  <joint name="drawer3_slide" type="prismatic">
    <origin xyz="0.11275 0 0.0693333326" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="1 -0 6.123234e-17"/>
    <limit lower="0" upper="0.16275" effort="100" velocity="10"/>
  </joint>
  <joint name="drawer2_slide" type="prismatic">
    <origin xyz="0.11275 0 0.00199999923" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link2"/>
    <axis xyz="1 -0 6.123234e-17"/>
    <limit lower="0" upper="0.16275" effort="100" velocity="10"/>
  </joint>
  <joint name="drawer1_slide" type="prismatic">
    <origin xyz="0.11275 0 -0.0653333341" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link3"/>
    <axis xyz="1 -0 6.123234e-17"/>
    <limit lower="0" upper="0.16275" effort="100" velocity="10"/>
  </joint>
</robot>

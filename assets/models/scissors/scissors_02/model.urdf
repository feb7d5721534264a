<?xml version="1.0"?>
<!-- exported by faom from scissors_02 (scissors template); lengths in metres -->
<robot name="scissors_02">
  <link name="link1">
    <inertial>
      <origin xyz="-0.0202455765 0.00639048349 -0.00281996625" rpy="0 0 0"/>
      <mass value="0.00243736932"/>
      <inertia ixx="1.36660324e-07" ixy="3.87192449e-07" ixz="-6.56202189e-08" iyy="2.54668555e-06" iyz="1.06056109e-08" izz="2.66808855e-06"/>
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
  <link name="link2">
    <inertial>
      <origin xyz="-0.0145979924 -0.00643278477 -0.000649884452" rpy="0 0 0"/>
      <mass value="0.00241939232"/>
      <inertia ixx="1.3565123e-07" ixy="-3.85514816e-07" ixz="6.4555017e-08" iyy="2.54261084e-06" iyz="1.01360068e-08" izz="2.6635866e-06"/>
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
  </link>
  <joint name="pivot" type="revolute">
    <origin xyz="-0.00575529155 -5.18267284e-06 0.00349999988" rpy="0 0 0"/>
    <parent link="link1"/>
    <child link="link2"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="0.959931089" effort="100" velocity="10"/>
  </joint>
</robot>

<?xml version="1.0"?>
<!-- exported by faom from scissors_03 (scissors template); lengths in metres -->
<robot name="scissors_03">
  <link name="link1">
    <inertial>
      <origin xyz="-0.029726221 0.0101712862 -0.00280080208" rpy="0 0 0"/>
      <mass value="0.00390118262"/>
      <inertia ixx="2.90875607e-07" ixy="1.08722541e-06" ixz="-1.59380231e-07" iyy="9.21772953e-06" iyz="1.95708896e-08" izz="9.48454314e-06"/>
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
      <origin xyz="-0.0220693539 -0.00955679493 -0.000651902002" rpy="0 0 0"/>
      <mass value="0.00405429314"/>
      <inertia ixx="4.80386257e-07" ixy="-1.36899717e-06" ixz="1.60089035e-07" iyy="9.3476033e-06" iyz="2.52878073e-08" izz="9.80328731e-06"/>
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
  </link>
  <joint name="pivot" type="revolute">
    <origin xyz="-0.00860309357 0.00299410499 0.00349999988" rpy="0 0 0"/>
    <parent link="link1"/>
    <child link="link2"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.13446401" effort="100" velocity="10"/>
  </joint>
</robot>

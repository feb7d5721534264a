<?xml version="1.0"?>
<!-- exported by faom from stapler_03 (stapler template); lengths in metres -->
<robot name="stapler_03">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.0015474670218868722 2.9134775494883726e-13 -0.0186562392605827" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0396338981282041"/>
      <inertia ixx="7.050268056604677e-06" ixy="-7.256807430927848e-15" ixz="8.85450603063021e-07" iyy="0.00010088638628081754" iyz="4.111225260332734e-16" izz="0.00010690026542692618"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/base_link/base_link.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/base_link_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_3.obj"/></geometry></collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.07139753727234871 -2.6584248005353618e-12 0.0078063551735147885" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0714747853223017"/>
      <inertia ixx="1.1680460523834416e-05" ixy="4.604087280542864e-14" ixz="3.362220805193224e-06" iyy="0.00013136381705490302" iyz="-5.696574795207059e-15" izz="0.00013150645626666007"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link1/link1.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link1_0.obj"/></geometry></collision>
  </link>
  <joint name="arm_hinge" type="revolute">
    <origin xyz="-0.0715043951 0.0 -0.00325303026" rpy="0.0 -0.0 0.0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="0.0" upper="1.4835298641951802" effort="100" velocity="10"/>
  </joint>
</robot>

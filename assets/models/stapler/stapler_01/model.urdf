<?xml version="1.0"?>
<!-- exported by faom from stapler_01 (stapler template); lengths in metres -->
<robot name="stapler_01">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.0021528137017344314 5.419437102316578e-12 -0.015864856117094157" rpy="0.0 -0.0 0.0"/>
      <mass value="0.02398950111073281"/>
      <inertia ixx="3.1311449318059273e-06" ixy="1.3340801851383368e-14" ixz="6.775376118710392e-07" iyy="4.7830172994266564e-05" iyz="-1.933799029056311e-15" izz="5.039010957908764e-05"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/base_link/base_link.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/base_link_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_3.obj"/></geometry></collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.06251341774529225 -1.3611134278893542e-12 0.005685597505041958" rpy="0.0 -0.0 0.0"/>
      <mass value="0.04721899428402216"/>
      <inertia ixx="5.688076847783187e-06" ixy="-1.073559955541673e-14" ixz="1.4163088038432263e-06" iyy="6.798398018487417e-05" iyz="1.2696395378528673e-15" izz="6.82227360306272e-05"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link1/link1.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link1_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_2.obj"/></geometry></collision>
  </link>
  <joint name="arm_hinge" type="revolute">
    <origin xyz="-0.061497791 0.0 -0.00164685367" rpy="0.0 -0.0 0.0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="0.0" upper="1.3089969389957472" effort="100" velocity="10"/>
  </joint>
</robot>

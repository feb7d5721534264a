<?xml version="1.0"?>
<!-- exported by faom from stapler_scan (stapler template); lengths in metres -->
<robot name="stapler_scan">
  <link name="base_link">
    <inertial>
      <origin xyz="0.0019526950017524057 -0.00022618458342129878 -0.014027290412534747" rpy="0.0 -0.0 0.0"/>
      <mass value="0.007968795042453646"/>
      <inertia ixx="8.378538511301094e-07" ixy="-9.060500169111349e-09" ixz="2.751496188383936e-07" iyy="2.750783622776816e-06" iyz="4.9888844898653885e-09" izz="3.144676604995576e-06"/>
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
      <origin xyz="0.03284294140623579 0.00027395996345157085 0.006998746517082837" rpy="0.0 -0.0 0.0"/>
      <mass value="0.006764992353988667"/>
      <inertia ixx="7.810300935400479e-07" ixy="1.808924099172004e-08" ixz="-1.061078848588321e-07" iyy="2.1876854496537064e-06" iyz="2.1850772006527926e-08" izz="2.4047081775096525e-06"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link1/link1.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link1_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_3.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_4.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_5.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_6.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_7.obj"/></geometry></collision>
  </link>
  <joint name="hinge" type="revolute">
    <origin xyz="-0.027262922 3.50303076e-05 -0.00205921016" rpy="0.0 -0.0 0.0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="0.0" upper="0.375" effort="100" velocity="10"/>
  </joint>
</robot>

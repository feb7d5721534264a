<?xml version="1.0"?>
<!-- rigid distractor medium_clamp from the real scan medium_clamp; metres; density 1000 kg/m^3 over its convex pieces -->
<robot name="medium_clamp">
  <link name="base_link">
    <inertial>
      <origin xyz="0.0074981407272352646 6.224269343889279e-05 0.0005837785959867511" rpy="0.0 -0.0 0.0"/>
      <mass value="0.05497958699179616"/>
      <inertia ixx="2.010316559478902e-05" ixy="4.39710581139835e-07" ixz="4.3307293720066863e-07" iyy="3.547535897531499e-05" iyz="-1.212902179560785e-07" izz="5.1963777989417664e-05"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/base_link.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/base_link_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_3.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_4.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_5.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_6.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_7.obj"/></geometry></collision>
  </link>
</robot>

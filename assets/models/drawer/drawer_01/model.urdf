<?xml version="1.0"?>
<!-- exported by faom from drawer_01 (drawer template); lengths in metres -->
<robot name="drawer_01">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.01775823411400204 -1.745565497701662e-17 0.0018397587497336234" rpy="0.0 -0.0 0.0"/>
      <mass value="0.5575629556467872"/>
      <inertia ixx="0.004354572177522329" ixy="-2.8093121553832202e-19" ixz="8.941780851112189e-07" iyy="0.003207172401316771" iyz="-1.3674329501267239e-19" izz="0.005430340468005723"/>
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
      <origin xyz="-0.07833757687657925 -4.3855977877038654e-17 -0.012441751225006467" rpy="0.0 -0.0 0.0"/>
      <mass value="0.26096425681856794"/>
      <inertia ixx="0.001488546354904181" ixy="-3.767807690179041e-19" ixz="-7.572630538485378e-05" iyy="0.0015828113707790521" iyz="1.1032521419926007e-19" izz="0.002626987424896815"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link1/link1.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link1_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_3.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_4.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_5.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_6.obj"/></geometry></collision>
  </link>
  <joint name="drawer1_slide" type="prismatic">
    <origin xyz="0.0922499992 0.0 0.00199999997" rpy="0.0 -0.0 0.0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="1.0 -1.50403894e-49 6.123234e-17"/>
    <limit lower="0.0" upper="0.13474999999999998" effort="100" velocity="10"/>
  </joint>
</robot>

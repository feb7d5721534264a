<?xml version="1.0"?>
<!-- exported by faom from cutter_01 (cutter template); lengths in metres -->
<robot name="cutter_01">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.003984866126216596 1.4033219437837793e-12 -0.003496567529988409" rpy="0.0 -0.0 0.0"/>
      <mass value="0.016121682024142613"/>
      <inertia ixx="9.017306987951382e-07" ixy="-6.902404194739993e-16" ixz="-6.017340293316237e-09" iyy="2.8993485937143763e-05" iyz="3.526187072049049e-17" izz="2.9421348410462504e-05"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/base_link/base_link.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/base_link_0.obj"/></geometry></collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.04315718986417143 4.336808689942018e-19 0.003671061816664854" rpy="0.0 -0.0 0.0"/>
      <mass value="0.001412464463607471"/>
      <inertia ixx="4.9591242574300066e-08" ixy="-7.551192467606291e-18" ixz="2.727211690174157e-08" iyy="1.062697247754262e-06" iyz="-5.326388832052272e-24" izz="1.0227437466418486e-06"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link1/link1.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link1_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_1.obj"/></geometry></collision>
  </link>
  <joint name="blade_slide" type="prismatic">
    <origin xyz="-0.075 0.0 -0.00344999994" rpy="0.0 -0.0 0.0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="1.0 0.0 6.123234e-17"/>
    <limit lower="0.0" upper="0.051500000000000004" effort="100" velocity="10"/>
  </joint>
</robot>

<?xml version="1.0"?>
<!-- exported by faom from box_01 (box template); lengths in metres -->
<robot name="box_01">
  <link name="base_link">
    <inertial>
      <origin xyz="0.0015535846950169674 -1.6479873021779667e-17 -0.01589881101141289" rpy="0.0 -0.0 0.0"/>
      <mass value="0.23048780707493166"/>
      <inertia ixx="0.000765408223372098" ixy="-1.4889251025954498e-20" ixz="7.565131986358279e-06" iyy="0.0012729567262765467" iyz="3.143286327701505e-20" izz="0.0017361026900570937"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/base_link/base_link.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/base_link_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_3.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_4.obj"/></geometry></collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.10529329826688236 9.472718990391525e-13 0.003920785895745226" rpy="0.0 -0.0 0.0"/>
      <mass value="0.1158971787355022"/>
      <inertia ixx="0.0001855050757863978" ixy="-1.0833946158981573e-14" ixz="5.65125230066295e-07" iyy="0.0004217056396022666" iyz="5.569976521457698e-16" izz="0.0006058183826916005"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link1/link1.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link1_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_1.obj"/></geometry></collision>
  </link>
  <joint name="lid_hinge" type="revolute">
    <origin xyz="-0.102744942 0.0 0.0365014633" rpy="0.0 -0.0 0.0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="0.0" upper="1.9198621771937625" effort="100" velocity="10"/>
  </joint>
</robot>

<?xml version="1.0"?>
<!-- exported by faom from scissors_scan (scissors template); lengths in metres -->
<robot name="scissors_scan">
  <link name="link1">
    <inertial>
      <origin xyz="-0.03230737521442214 0.022172950210174566 -0.0006764342539637287" rpy="0.0 -0.0 0.0"/>
      <mass value="0.019574224521094388"/>
      <inertia ixx="2.037052687915888e-06" ixy="-1.6954721125656784e-07" ixz="2.381648074790302e-07" iyy="4.04054310250143e-05" iyz="8.176187791724604e-09" izz="4.202545968276317e-05"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link1/link1.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link1_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_3.obj"/></geometry></collision>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="-0.03690237181641421 -0.021978338748945756 8.159574377604396e-05" rpy="0.0 -0.0 0.0"/>
      <mass value="0.020761866577540616"/>
      <inertia ixx="7.480057555951094e-06" ixy="-1.1974500508458654e-05" ixz="-6.701478558487617e-07" iyy="3.050514547730691e-05" iyz="-2.7062449852509715e-07" izz="3.7414215439642307e-05"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link2/link2.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link2_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_3.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_4.obj"/></geometry></collision>
  </link>
  <joint name="pivot" type="revolute">
    <origin xyz="0.002901074 0.0176879276 0.00039752895" rpy="0.0 -0.0 0.0"/>
    <parent link="link1"/>
    <child link="link2"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="0.0" upper="1.0" effort="100" velocity="10"/>
  </joint>
</robot>

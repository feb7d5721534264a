<?xml version="1.0"?>
<!-- exported by faom from box_03 (box template); lengths in metres -->
<robot name="box_03">
  <link name="base_link">
    <inertial>
      <origin xyz="0.0016729994877344133 4.215513762366991e-18 -0.018628158302902965" rpy="0.0 -0.0 0.0"/>
      <mass value="0.3320092580254939"/>
      <inertia ixx="0.001535780348334782" ixy="4.393540159493855e-21" ixz="1.1465875747504519e-05" iyy="0.002682105869362554" iyz="-6.186362104979168e-20" izz="0.003523088794133483"/>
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
      <origin xyz="0.12519756013079367 8.12840813078891e-12 0.003944015741386299" rpy="0.0 -0.0 0.0"/>
      <mass value="0.1579287347350935"/>
      <inertia ixx="0.00033108791383238675" ixy="-1.574959857153018e-13" ixz="6.777063679807784e-07" iyy="0.0008146711201562545" iyz="3.6474743528383934e-15" izz="0.0011439212405461856"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link1/link1.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link1_0.obj"/></geometry></collision>
  </link>
  <joint name="lid_hinge" type="revolute">
    <origin xyz="-0.12274634 0.0 0.046498928" rpy="0.0 -0.0 0.0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="0.0" upper="2.007128639793479" effort="100" velocity="10"/>
  </joint>
</robot>

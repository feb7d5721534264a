<?xml version="1.0"?>
<!-- exported by faom from scissors_03 (scissors template); lengths in metres -->
<robot name="scissors_03">
  <link name="link1">
    <inertial>
      <origin xyz="-0.029726214647330364 0.010171287133797046 -0.0028008019221629423" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0039011826197010635"/>
      <inertia ixx="2.908756118625753e-07" ixy="1.0872254576192714e-06" ixz="-1.5938025583986158e-07" iyy="9.217730982659624e-06" iyz="1.957089159398172e-08" izz="9.484544592740953e-06"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link1/link1.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link1_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_1.obj"/></geometry></collision>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="-0.022067640015370017 -0.009562396618153139 -0.0006519020897800095" rpy="0.0 -0.0 0.0"/>
      <mass value="0.00405429350283083"/>
      <inertia ixx="4.803862848585412e-07" ixy="-1.368997318978939e-06" ixz="1.600890677325469e-07" iyy="9.347605295410398e-06" iyz="2.528780989191869e-08" izz="9.803289336417903e-06"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link2/link2.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link2_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_3.obj"/></geometry></collision>
  </link>
  <joint name="pivot" type="revolute">
    <origin xyz="-0.00860480354 0.00299970972 0.00349999988" rpy="0.0 -0.0 0.0"/>
    <parent link="link1"/>
    <child link="link2"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="0.0" upper="1.1344640137963142" effort="100" velocity="10"/>
  </joint>
</robot>

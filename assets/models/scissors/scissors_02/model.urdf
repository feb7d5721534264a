<?xml version="1.0"?>
<!-- exported by faom from scissors_02 (scissors template); lengths in metres -->
<robot name="scissors_02">
  <link name="link1">
    <inertial>
      <origin xyz="-0.0202455763132445 0.006390482913913057 -0.0028199662362266256" rpy="0.0 -0.0 0.0"/>
      <mass value="0.002437369408618368"/>
      <inertia ixx="1.366603065332118e-07" ixy="3.8719242732374857e-07" ixz="-6.562022331578891e-08" iyy="2.546685766263491e-06" iyz="1.0605610461328587e-08" izz="2.6680887464656703e-06"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link1/link1.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link1_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_1.obj"/></geometry></collision>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="-0.014604981651064691 -0.0064428241447357995 -0.0006498844621521645" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0024193924091672706"/>
      <inertia ixx="1.3565121264250763e-07" ixy="-3.8551479524090225e-07" ixz="6.455502170724899e-08" iyy="2.5426110522080786e-06" iyz="1.0136006447975495e-08" izz="2.663586794113627e-06"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link2/link2.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link2_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_1.obj"/></geometry></collision>
  </link>
  <joint name="pivot" type="revolute">
    <origin xyz="-0.00574830209 4.85728201e-06 0.00349999988" rpy="0.0 -0.0 0.0"/>
    <parent link="link1"/>
    <child link="link2"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="0.0" upper="0.9599310885968813" effort="100" velocity="10"/>
  </joint>
</robot>

<?xml version="1.0"?>
<!-- exported by faom from scissors_01 (scissors template); lengths in metres -->
<robot name="scissors_01">
  <link name="link1">
    <inertial>
      <origin xyz="-0.02813367693801426 0.0069022495282896335 -0.0028588042430020867" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0031395435700512257"/>
      <inertia ixx="1.9711233335254294e-07" ixy="6.72544648212116e-07" ixz="-1.0381263381529033e-07" iyy="5.163095783402857e-06" iyz="1.3905197913778139e-08" izz="5.340578112047653e-06"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link1/link1.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link1_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_1.obj"/></geometry></collision>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="-0.020651964864627607 -0.006938364493438119 -0.0006176046651803874" rpy="0.0 -0.0 0.0"/>
      <mass value="0.003121566606873178"/>
      <inertia ixx="1.9597624016339038e-07" ixy="-6.699821539373459e-07" ixz="1.0229181001203086e-07" iyy="5.155198140074378e-06" iyz="1.3393981648208784e-08" izz="5.332136692948378e-06"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link2/link2.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link2_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_1.obj"/></geometry></collision>
  </link>
  <joint name="pivot" type="revolute">
    <origin xyz="-0.0075999645 -3.63503299e-06 0.00349999988" rpy="0.0 -0.0 0.0"/>
    <parent link="link1"/>
    <child link="link2"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="0.0" upper="1.0471975511965976" effort="100" velocity="10"/>
  </joint>
</robot>

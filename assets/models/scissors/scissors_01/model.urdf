<?xml version="1.0"?>
<!-- exported by faom from scissors_01 (scissors template); lengths in metres -->
<robot name="scissors_01">
  <link name="link1">
    <inertial>
      <origin xyz="-0.0281336798 0.00690225062 -0.00285880424" rpy="0 0 0"/>
      <mass value="0.00313954319"/>
      <inertia ixx="1.97112348e-07" ixy="6.72544663e-07" ixz="-1.03812618e-07" iyy="5.16309498e-06" iyz="1.39051982e-08" izz="5.34057733e-06"/>
    </inertial>
    <visual name="link1">
      <geometry><mesh filename="meshes/link1/link1.obj"/></geometry>
    </visual>
    <collision name="link1_0">
      <geometry><mesh filename="collision/link1_0.obj"/></geometry>
    </collision>
    <collision name="link1_1">
      <geometry><mesh filename="collision/link1_1.obj"/></geometry>
    </collision>
    <collision name="link1_2">
      <geometry><mesh filename="collision/link1_2.obj"/></geometry>
    </collision>
    <collision name="link1_3">
      <geometry><mesh filename="collision/link1_3.obj"/></geometry>
    </collision>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="-0.0206323438 -0.0069477342 -0.00061760466" rpy="0 0 0"/>
      <mass value="0.00312156623"/>
      <inertia ixx="1.95976255e-07" ixy="-6.69982168e-07" ixz="1.02291794e-07" iyy="5.15519734e-06" iyz="1.33939818e-08" izz="5.33213591e-06"/>
    </inertial>
    <visual name="link2">
      <geometry><mesh filename="meshes/link2/link2.obj"/></geometry>
    </visual>
    <collision name="link2_0">
      <geometry><mesh filename="collision/link2_0.obj"/></geometry>
    </collision>
    <collision name="link2_1">
      <geometry><mesh filename="collision/link2_1.obj"/></geometry>
    </collision>
    <collision name="link2_2">
      <geometry><mesh filename="collision/link2_2.obj"/></geometry>
    </collision>
    <collision name="link2_3">
      <geometry><mesh filename="collision/link2_3.obj"/></geometry>
    </collision>
  </link>
  <joint name="pivot" type="revolute">
    <origin xyz="-0.00761958847 5.73357094e-06 0.00349999988" rpy="0 0 0"/>
    <parent link="link1"/>
    <child link="link2"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.04719755" effort="100" velocity="10"/>
  </joint>
</robot>

<?xml version="1.0"?>
<!-- rigid distractor soap from the real scan soap; metres; density 1000 kg/m^3 over its convex pieces -->
<robot name="soap">
  <link name="base_link">
    <inertial>
      <origin xyz="0.0001433895586692973 -8.784828164366636e-06 -5.93105205331944e-05" rpy="0.0 -0.0 0.0"/>
      <mass value="0.09209236160686401"/>
      <inertia ixx="1.766967603569957e-05" ixy="-5.382877553953076e-08" ixz="6.628247038432304e-07" iyy="5.560752310026648e-05" iyz="-1.6262577383840344e-07" izz="6.134238799078941e-05"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/base_link.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/base_link_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_1.obj"/></geometry></collision>
  </link>
</robot>

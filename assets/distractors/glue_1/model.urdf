<?xml version="1.0"?>
<!-- rigid distractor glue_1 from the real scan glue_1; metres; density 700 kg/m^3 over its convex pieces -->
<robot name="glue_1">
  <link name="base_link">
    <inertial>
      <origin xyz="-6.40630632192721e-05 0.00029890030882123416 -0.017995847915674795" rpy="0.0 -0.0 0.0"/>
      <mass value="0.07555476416847917"/>
      <inertia ixx="6.545459851565208e-05" ixy="1.3126128296876573e-07" ixz="-2.06089946855651e-08" iyy="5.4298560599164415e-05" iyz="1.2733156628731163e-06" izz="1.9167715352043184e-05"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/base_link.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/base_link_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_2.obj"/></geometry></collision>
  </link>
</robot>

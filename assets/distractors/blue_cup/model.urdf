<?xml version="1.0"?>
<!-- rigid distractor blue_cup from the real scan blue_cup; metres; density 600 kg/m^3 over its convex pieces -->
<robot name="blue_cup">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.007842738094138341 7.445995720194339e-05 -0.004107580477622162" rpy="0.0 -0.0 0.0"/>
      <mass value="0.03783615861062171"/>
      <inertia ixx="3.575274734656467e-05" ixy="3.0911320772169436e-08" ixz="-2.0899394645076985e-06" iyy="4.671011786618411e-05" iyz="9.521807888023488e-08" izz="5.094775936954172e-05"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/base_link.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/base_link_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_3.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_4.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_5.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_6.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_7.obj"/></geometry></collision>
  </link>
</robot>

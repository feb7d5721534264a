<?xml version="1.0"?>
<!-- exported by faom from stapler_02 (stapler template); lengths in metres -->
<robot name="stapler_02">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.002363558257915878 8.13941156228154e-12 -0.013447713668806486" rpy="0.0 -0.0 0.0"/>
      <mass value="0.01650409497462726"/>
      <inertia ixx="1.6560333443401614e-06" ixy="-2.033826750973668e-15" ixz="4.875153069841524e-07" iyy="2.1002206405320197e-05" iyz="-2.0521242058431913e-16" izz="2.218235142710333e-05"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/base_link/base_link.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/base_link_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_3.obj"/></geometry></collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.04868864192348715 2.5083062761053945e-12 0.0039274257339062014" rpy="0.0 -0.0 0.0"/>
      <mass value="0.02751264624877991"/>
      <inertia ixx="2.395202657714125e-06" ixy="5.147261601289655e-16" ixz="4.295192060843343e-07" iyy="2.5295571406854254e-05" iyz="-6.086799046804976e-16" izz="2.5406737321321284e-05"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link1/link1.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link1_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_3.obj"/></geometry></collision>
  </link>
  <joint name="arm_hinge" type="revolute">
    <origin xyz="-0.046499285 0.0 0.000524188465" rpy="0.0 -0.0 0.0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="0.0" upper="1.1344640137963142" effort="100" velocity="10"/>
  </joint>
</robot>

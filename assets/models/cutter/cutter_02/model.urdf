<?xml version="1.0"?>
<!-- exported by faom from cutter_02 (cutter template); lengths in metres -->
<robot name="cutter_02">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.004909440661390955 -1.4528839233387561e-13 -0.003468968771627693" rpy="0.0 -0.0 0.0"/>
      <mass value="0.006942241395504072"/>
      <inertia ixx="2.2999198196675623e-07" ixy="2.775292069477311e-17" ixz="-2.753065688715469e-10" iyy="9.220605143346484e-06" iyz="2.1303033635970035e-18" izz="9.339457903426761e-06"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/base_link/base_link.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/base_link_0.obj"/></geometry></collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.03987633122372572 -1.0706496453294356e-18 0.00355733609345969" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0012334244620032697"/>
      <inertia ixx="3.497924353023119e-08" ixy="-7.551203372819445e-18" ixz="8.431491396692752e-09" iyy="5.600267166225166e-07" iyz="8.917283672618317e-24" izz="5.344775048907586e-07"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link1/link1.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link1_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_1.obj"/></geometry></collision>
  </link>
  <joint name="blade_slide" type="prismatic">
    <origin xyz="-0.065 0.0 -0.0034499997" rpy="0.0 -0.0 0.0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="1.0 0.0 6.123234e-17"/>
    <limit lower="0.0" upper="0.0415" effort="100" velocity="10"/>
  </joint>
</robot>

<?xml version="1.0"?>
<!-- rigid distractor black_marker from the real scan black_marker; metres; density 550 kg/m^3 over its convex pieces -->
<robot name="black_marker">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.0018904333538457196 0.0003385157597503691 0.0001757657641505644" rpy="0.0 -0.0 0.0"/>
      <mass value="0.015020602225637706"/>
      <inertia ixx="4.601847937140541e-07" ixy="-1.2457199487885753e-07" ixz="-4.793683403858965e-08" iyy="2.4716684685688746e-05" iyz="1.9970995957617717e-09" izz="2.47212546208283e-05"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/base_link.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/base_link_0.obj"/></geometry></collision>
  </link>
</robot>

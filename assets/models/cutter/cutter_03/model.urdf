<?xml version="1.0"?>
<!-- exported by faom from cutter_03 (cutter template); lengths in metres -->
<robot name="cutter_03">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.003495875409278316 -1.3586111944664803e-12 -0.0035041432380991597" rpy="0.0 -0.0 0.0"/>
      <mass value="0.028556122939388286"/>
      <inertia ixx="2.2888859913899976e-06" ixy="1.3369694068183017e-15" ixz="-2.0879057597188165e-08" iyy="6.689527614984553e-05" iyz="3.7485535185361565e-16" izz="6.789417750559727e-05"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/base_link/base_link.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/base_link_0.obj"/></geometry></collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.047348604904273936 -2.710505431213761e-20 0.0036286977948395407" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0016482644618881338"/>
      <inertia ixx="7.039123812174229e-08" ixy="3.1236508855729576e-18" ixz="5.7278101540149166e-08" iyy="1.9411621999062058e-06" iyz="-1.337908095254836e-24" izz="1.8806780287066177e-06"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link1/link1.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link1_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_1.obj"/></geometry></collision>
  </link>
  <joint name="blade_slide" type="prismatic">
    <origin xyz="-0.085 0.0 -0.00345000019" rpy="0.0 -0.0 0.0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="1.0 0.0 6.123234e-17"/>
    <limit lower="0.0" upper="0.0615" effort="100" velocity="10"/>
  </joint>
</robot>

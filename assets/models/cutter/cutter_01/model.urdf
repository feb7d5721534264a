<?xml version="1.0"?>
<!-- exported by faom from cutter_01 (cutter template); lengths in metres -->
<robot name="cutter_01">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.00398486612 4.41990818e-13 -0.00349656753" rpy="0 0 0"/>
      <mass value="0.016121682"/>
      <inertia ixx="9.01730699e-07" ixy="-2.17054993e-16" ixz="-6.01734012e-09" iyy="2.89934859e-05" iyz="9.10071081e-17" izz="2.94213484e-05"/>
    </inertial>
    <visual name="base_link">
      <geometry><mesh filename="meshes/base_link/base_link.obj"/></geometry>
    </visual>
    <collision name="base_link_0">
      <geometry><mesh filename="collision/base_link_0.obj"/></geometry>
    </collision>
    <collision name="base_link_1">
      <geometry><mesh filename="collision/base_link_1.obj"/></geometry>
    </collision>
    <collision name="base_link_2">
      <geometry><mesh filename="collision/base_link_2.obj"/></geometry>
    </collision>
    <collision name="base_link_3">
      <geometry><mesh filename="collision/base_link_3.obj"/></geometry>
    </collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.0431571929 -2.93781448e-13 0.0036710615" rpy="0 0 0"/>
      <mass value="0.00141246454"/>
      <inertia ixx="4.95912464e-08" ixy="-4.89381621e-19" ixz="2.7272141e-08" iyy="1.06269754e-06" iyz="3.73613251e-18" izz="1.02274404e-06"/>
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
  </link>
  <joint name="blade_slide" type="prismatic">
    <origin xyz="-0.075 0 -0.00344999994" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="1 0 6.123234e-17"/>
    <limit lower="0" upper="0.0515" effort="100" velocity="10"/>
  </joint>
</robot>

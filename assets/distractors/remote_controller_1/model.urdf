<?xml version="1.0"?>
<!-- rigid distractor remote_controller_1 from the real scan remote_controller_1; metres; density 800 kg/m^3 over its convex pieces -->
<robot name="remote_controller_1">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.00032817893135546897 -0.00032777535312312816 -0.0007777035963484596" rpy="0.0 -0.0 0.0"/>
      <mass value="0.08769548002870134"/>
      <inertia ixx="1.4104982487756957e-05" ixy="-6.544713126098441e-07" ixz="1.911574662704335e-06" iyy="0.0001766458919991375" iyz="-1.7528481591828053e-07" izz="0.0001864041177018477"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/base_link.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/base_link_0.obj"/></geometry></collision>
  </link>
</robot>

<?xml version="1.0"?>
<!-- exported by faom from drawer_02 (drawer template); lengths in metres -->
<robot name="drawer_02">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.01871944917804931 -2.5478751053409354e-18 0.001831435354202113" rpy="0.0 -0.0 0.0"/>
      <mass value="1.2276444079300846"/>
      <inertia ixx="0.015283174977621251" ixy="-1.8611563782443123e-20" ixz="2.2700852352420405e-06" iyy="0.014628024378256312" iyz="-2.5804416196474544e-18" izz="0.01208931089587808"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/base_link/base_link.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/base_link_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_3.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_4.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_5.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_6.obj"/></geometry></collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="-0.08898396079414961 3.257078851418016e-16 -0.011846514683542997" rpy="0.0 -0.0 0.0"/>
      <mass value="0.21793322790250244"/>
      <inertia ixx="0.0009858222753919513" ixy="-5.47306637235125e-18" ixz="-5.854088993466992e-05" iyy="0.0014358571642382725" iyz="1.6961209213429121e-18" izz="0.0021863144876773234"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link1/link1.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link1_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_3.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_4.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_5.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_6.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_7.obj"/></geometry></collision>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="-0.08898394880438523 3.267514297328189e-16 -0.011846495280566896" rpy="0.0 -0.0 0.0"/>
      <mass value="0.2179330999120615"/>
      <inertia ixx="0.000985821890220843" ixy="-5.4332712300692066e-18" ixz="-5.854082517272911e-05" iyy="0.0014358566268895855" iyz="1.8037319491572326e-18" izz="0.0021863136950834813"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link2/link2.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link2_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_3.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_4.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_5.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_6.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_7.obj"/></geometry></collision>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="-0.08898395017598189 2.802662615875029e-16 -0.011846497127371994" rpy="0.0 -0.0 0.0"/>
      <mass value="0.21793310087629353"/>
      <inertia ixx="0.0009858219068105867" ixy="-5.748026377842705e-18" ixz="-5.854081178985417e-05" iyy="0.0014358566379293987" iyz="1.831274478615834e-18" izz="0.00218631371489373"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link3/link3.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link3_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link3_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link3_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link3_3.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link3_4.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link3_5.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link3_6.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link3_7.obj"/></geometry></collision>
  </link>
  <joint name="drawer3_slide" type="prismatic">
    <origin xyz="0.102250003 0.0 0.0860000007" rpy="0.0 -0.0 0.0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="0.0" upper="0.14875" effort="100" velocity="10"/>
  </joint>
  <joint name="drawer2_slide" type="prismatic">
    <origin xyz="0.102250003 0.0 0.00200000072" rpy="0.0 -0.0 0.0"/>
    <parent link="base_link"/>
    <child link="link2"/>
    <axis xyz="1.0 -1.50403894e-49 6.123234e-17"/>
    <limit lower="0.0" upper="0.14875" effort="100" velocity="10"/>
  </joint>
  <joint name="drawer1_slide" type="prismatic">
    <origin xyz="0.102250003 0.0 -0.0819999993" rpy="0.0 -0.0 0.0"/>
    <parent link="base_link"/>
    <child link="link3"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="0.0" upper="0.14875" effort="100" velocity="10"/>
  </joint>
</robot>

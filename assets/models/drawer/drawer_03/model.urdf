<?xml version="1.0"?>
<!-- exported by faom from drawer_03 (drawer template); lengths in metres -->
<robot name="drawer_03">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.018060133267459116 -3.469446951953614e-18 0.0018978203838632564" rpy="0.0 -0.0 0.0"/>
      <mass value="1.6413991617159052"/>
      <inertia ixx="0.02502134199832838" ixy="-1.1315830779725419e-18" ixz="1.8130427012953943e-06" iyy="0.017147781612468344" iyz="-7.031035206700735e-20" izz="0.02588984812239198"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/base_link/base_link.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/base_link_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_3.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_4.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_5.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_6.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/base_link_7.obj"/></geometry></collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="-0.0979291260070473 -1.4506218492041367e-13 -0.012029060248399935" rpy="0.0 -0.0 0.0"/>
      <mass value="0.2783790238540124"/>
      <inertia ixx="0.002463602226142464" ixy="4.23418380346259e-15" ixz="-7.946048214291853e-05" iyy="0.0020650340575186442" iyz="4.114160620364182e-16" izz="0.004358318061741397"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link1/link1.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link1_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_3.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link1_4.obj"/></geometry></collision>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="-0.09792910387746374 -1.0706312138925034e-13 -0.012029049949435305" rpy="0.0 -0.0 0.0"/>
      <mass value="0.27837880345059723"/>
      <inertia ixx="0.0024636007641573665" ixy="3.283813870619031e-15" ixz="-7.946047041828647e-05" iyy="0.002065033048315736" iyz="7.233366686458503e-16" izz="0.004358315655243809"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link2/link2.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link2_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_3.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link2_4.obj"/></geometry></collision>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="-0.09792910655537022 -2.060749574456233e-13 -0.012029048706154571" rpy="0.0 -0.0 0.0"/>
      <mass value="0.2783787886444038"/>
      <inertia ixx="0.0024636006120893586" ixy="6.098108858614694e-15" ixz="-7.946043383491195e-05" iyy="0.002065032890671426" iyz="9.487662364309721e-16" izz="0.004358315398183151"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/link3/link3.obj"/></geometry></visual>
    <collision><geometry><mesh filename="collision/link3_0.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link3_1.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link3_2.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link3_3.obj"/></geometry></collision>
    <collision><geometry><mesh filename="collision/link3_4.obj"/></geometry></collision>
  </link>
  <joint name="drawer3_slide" type="prismatic">
    <origin xyz="0.11275 0.0 0.0693333326" rpy="0.0 -0.0 0.0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="1.0 -1.50403894e-49 6.123234e-17"/>
    <limit lower="0.0" upper="0.16274999999999998" effort="100" velocity="10"/>
  </joint>
  <joint name="drawer2_slide" type="prismatic">
    <origin xyz="0.11275 0.0 0.00199999923" rpy="0.0 -0.0 0.0"/>
    <parent link="base_link"/>
    <child link="link2"/>
    <axis xyz="1.0 -1.50403894e-49 6.123234e-17"/>
    <limit lower="0.0" upper="0.16274999999999998" effort="100" velocity="10"/>
  </joint>
  <joint name="drawer1_slide" type="prismatic">
    <origin xyz="0.11275 0.0 -0.0653333341" rpy="0.0 -0.0 0.0"/>
    <parent link="base_link"/>
    <child link="link3"/>
    <axis xyz="1.0 -1.50403894e-49 6.123234e-17"/>
    <limit lower="0.0" upper="0.16274999999999998" effort="100" velocity="10"/>
  </joint>
</robot>

<?xml version="1.0"?>
<!--
  NTUA's Cepheus air-bearing free-flyer (CSL-NTUA) in the planar form of docs/robots.md, written
  here from the numbers of one public model: the Gazebo xacro of
  Desoforos/cepheus_impedance_tsoulias @db0f0f8, src/cepheus_description/urdf/cepheus.xacro.
  Facts only: no part of that file is copied; scenarios/cepheus_reach.toml cites each number.
  - base: 13.3 kg, izz 0.160875 kg m^2, its frame here at the xacro's base inertial origin
    (0.0024, 0.02937) m, so the shoulders at the xacro's (0.17271, +-0.091404) m sit at
    (0.17031, 0.062034) and (0.17031, -0.120774) m;
  - each arm: upper arm 0.181 m, 0.083 kg; forearm 0.160 m with the grip held fixed, 0.187 +
    0.035 kg; izz 0.000346 kg m^2; CMs at the links' middles; efforts 20 and 2 N m, the xacro's
    joint ranges.
  tests/scenario/test_urdf.py holds it to cepheus_reach.toml's robot, number for number.
-->
<robot name="cepheus_planar">
  <link name="world"/>
  <link name="slider_x"/>
  <link name="slider_y"/>
  <joint name="base_x" type="prismatic">
    <parent link="world"/><child link="slider_x"/>
    <axis xyz="1 0 0"/><limit lower="-10" upper="10" effort="1" velocity="1"/>
  </joint>
  <joint name="base_y" type="prismatic">
    <parent link="slider_x"/><child link="slider_y"/>
    <axis xyz="0 1 0"/><limit lower="-10" upper="10" effort="1" velocity="1"/>
  </joint>
  <joint name="base_yaw" type="continuous">
    <parent link="slider_y"/><child link="base"/>
    <axis xyz="0 0 1"/><limit effort="0.46" velocity="1"/>
  </joint>
  <link name="base">
    <inertial><origin xyz="0 0 0"/><mass value="13.3"/>
      <inertia ixx="0.0804375" iyy="0.0804375" izz="0.160875" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><cylinder radius="0.2" length="0.3"/></geometry></visual>
  </link>

  <joint name="shoulder1" type="revolute">
    <parent link="base"/><child link="arm1"/>
    <origin xyz="0.17031 0.062034 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.86" upper="2.54" effort="20" velocity="5"/>
  </joint>
  <link name="arm1">
    <inertial><origin xyz="0.0905 0 0"/><mass value="0.083"/>
      <inertia ixx="0.000001" iyy="0.000346" izz="0.000346" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="elbow1" type="revolute">
    <parent link="arm1"/><child link="arm1_forearm"/>
    <origin xyz="0.181 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="1.5" effort="2" velocity="5"/>
  </joint>
  <link name="arm1_forearm">
    <inertial><origin xyz="0.08 0 0"/><mass value="0.222"/>
      <inertia ixx="0.000001" iyy="0.000346" izz="0.000346" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="arm1_tip_joint" type="fixed">
    <parent link="arm1_forearm"/><child link="arm1_tip"/><origin xyz="0.16 0 0"/>
  </joint>
  <link name="arm1_tip"/>

  <joint name="shoulder2" type="revolute">
    <parent link="base"/><child link="arm2"/>
    <origin xyz="0.17031 -0.120774 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.86" upper="2.54" effort="20" velocity="5"/>
  </joint>
  <link name="arm2">
    <inertial><origin xyz="0.0905 0 0"/><mass value="0.083"/>
      <inertia ixx="0.000001" iyy="0.000346" izz="0.000346" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="elbow2" type="revolute">
    <parent link="arm2"/><child link="arm2_forearm"/>
    <origin xyz="0.181 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="1.5" effort="2" velocity="5"/>
  </joint>
  <link name="arm2_forearm">
    <inertial><origin xyz="0.08 0 0"/><mass value="0.222"/>
      <inertia ixx="0.000001" iyy="0.000346" izz="0.000346" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="arm2_tip_joint" type="fixed">
    <parent link="arm2_forearm"/><child link="arm2_tip"/><origin xyz="0.16 0 0"/>
  </joint>
  <link name="arm2_tip"/>
</robot>

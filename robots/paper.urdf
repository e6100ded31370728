<?xml version="1.0"?>
<!--
  The paper's free-flyer (Moosavian, Rastegari, Papadopoulos, "Multiple Impedance Control for
  Space Free-Flying Robots", Tables 1 and 2) written as a URDF, the way a user describes their
  own robot: the planar form world -> prismatic x -> prismatic y -> revolute z -> base, then
  one serial chain per appendage, each ending in a massless tip link.
  The mount angles are the ones decided in scenarios/base.toml (arm 1 at 180 deg, arm 2 at
  -45 deg, the antenna at -90 deg, all 0.5 m from the base CM).
  tests/scenario/test_urdf.py holds this file to scenarios/base.toml's robot, number for
  number, and to MuJoCo's own compile of it; scenarios/urdf_fig4_mdes_1.toml runs it.
-->
<robot name="paper_free_flyer">
  <link name="world"/>
  <link name="slider_x"/>
  <link name="slider_y"/>
  <joint name="base_x" type="prismatic">
    <parent link="world"/><child link="slider_x"/>
    <axis xyz="1 0 0"/><limit lower="-100" upper="100" effort="100" velocity="10"/>
  </joint>
  <joint name="base_y" type="prismatic">
    <parent link="slider_x"/><child link="slider_y"/>
    <axis xyz="0 1 0"/><limit lower="-100" upper="100" effort="100" velocity="10"/>
  </joint>
  <joint name="base_yaw" type="continuous">
    <parent link="slider_y"/><child link="base"/>
    <axis xyz="0 0 1"/><limit effort="20" velocity="10"/>
  </joint>

  <!-- Table 1: 50 kg, 10 kg m^2 about z (a flat plate: ixx = iyy = izz / 2) -->
  <link name="base">
    <inertial><origin xyz="0 0 0"/><mass value="50"/>
      <inertia ixx="5" iyy="5" izz="10" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><box size="1 1 0.1"/></geometry></visual>
  </link>

  <!-- Arm 1 (grasps the object with a pivot): Table 2, bodies 1-1 and 1-2 -->
  <joint name="th11" type="revolute">
    <parent link="base"/><child link="arm1"/>
    <origin xyz="-0.5 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.3" upper="6.3" effort="70" velocity="10"/>
  </joint>
  <link name="arm1">
    <inertial><origin xyz="0.5 0 0"/><mass value="4"/>
      <inertia ixx="0.001" iyy="0.5" izz="0.5" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.03" length="1"/></geometry></visual>
  </link>
  <joint name="th12" type="revolute">
    <parent link="arm1"/><child link="arm1_link2"/>
    <origin xyz="1 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.3" upper="6.3" effort="70" velocity="10"/>
  </joint>
  <link name="arm1_link2">
    <inertial><origin xyz="0.5 0 0"/><mass value="3"/>
      <inertia ixx="0.001" iyy="0.25" izz="0.25" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.03" length="1"/></geometry></visual>
  </link>
  <joint name="arm1_tip_joint" type="fixed">
    <parent link="arm1_link2"/><child link="arm1_tip"/><origin xyz="1 0 0"/>
  </joint>
  <link name="arm1_tip"/>

  <!-- Arm 2 (holds the object through the RCC): bodies 2-1 and 2-2, mounted at -45 deg:
       (0.5 cos(-45 deg), 0.5 sin(-45 deg)) to double precision -->
  <joint name="th21" type="revolute">
    <parent link="base"/><child link="arm2"/>
    <origin xyz="0.3535533905932738 -0.35355339059327373 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.3" upper="6.3" effort="70" velocity="10"/>
  </joint>
  <link name="arm2">
    <inertial><origin xyz="0.5 0 0"/><mass value="4"/>
      <inertia ixx="0.001" iyy="0.5" izz="0.5" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.03" length="1"/></geometry></visual>
  </link>
  <joint name="th22" type="revolute">
    <parent link="arm2"/><child link="arm2_link2"/>
    <origin xyz="1 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.3" upper="6.3" effort="70" velocity="10"/>
  </joint>
  <link name="arm2_link2">
    <inertial><origin xyz="0.5 0 0"/><mass value="3"/>
      <inertia ixx="0.001" iyy="0.25" izz="0.25" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.03" length="1"/></geometry></visual>
  </link>
  <joint name="arm2_tip_joint" type="fixed">
    <parent link="arm2_link2"/><child link="arm2_tip"/><origin xyz="1 0 0"/>
  </joint>
  <link name="arm2_tip"/>

  <!-- The antenna: body 3-1, mounted at -90 deg -->
  <joint name="th31" type="revolute">
    <parent link="base"/><child link="antenna"/>
    <origin xyz="0 -0.5 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.3" upper="6.3" effort="70" velocity="10"/>
  </joint>
  <link name="antenna">
    <inertial><origin xyz="0.25 0 0"/><mass value="5"/>
      <inertia ixx="0.01" iyy="2" izz="2" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.05" length="0.5"/></geometry></visual>
  </link>
  <joint name="antenna_tip_joint" type="fixed">
    <parent link="antenna"/><child link="antenna_tip"/><origin xyz="0.5 0 0"/>
  </joint>
  <link name="antenna_tip"/>
</robot>

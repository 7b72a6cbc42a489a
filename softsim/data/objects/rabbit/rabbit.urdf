<?xml version="1.0"?>
<!-- Written by softsim.world.mesh_import; regenerate instead of editing. -->
<robot name="rabbit">
  <link name="base">
    <contact>
      <lateral_friction value="0.65"/>
      <spinning_friction value="0.001"/>
      <rolling_friction value="0"/>
    </contact>
    <inertial>
      <origin xyz="-0.0059018876 -7.07576843e-05 0.0287583977" rpy="-0.00120204993 -0.161692622 -0.0050356039"/>
      <mass value="0.114924855"/>
      <inertia ixx="2.67031399e-05" ixy="0" ixz="0" iyy="7.32381686e-05" iyz="0" izz="6.44422231e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="visual.obj" scale="1 1 1"/></geometry>
      <material name="rabbit_colour"><color rgba="0.92 0.9 0.85 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="collision_00.obj" scale="1 1 1"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="collision_01.obj" scale="1 1 1"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="collision_02.obj" scale="1 1 1"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="collision_03.obj" scale="1 1 1"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="collision_04.obj" scale="1 1 1"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="collision_05.obj" scale="1 1 1"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="collision_06.obj" scale="1 1 1"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="collision_07.obj" scale="1 1 1"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="collision_08.obj" scale="1 1 1"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="collision_09.obj" scale="1 1 1"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="collision_10.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>

<?xml version="1.0"?>
<!-- Written by softsim.world.mesh_import; regenerate instead of editing. -->
<robot name="tap">
  <link name="base">
    <contact>
      <lateral_friction value="0.55"/>
      <spinning_friction value="0.001"/>
      <rolling_friction value="0"/>
    </contact>
    <inertial>
      <origin xyz="-0.0135754926 4.21116267e-12 0.0400988555" rpy="-8.0546445e-11 0.366530271 3.02552946e-10"/>
      <mass value="0.0659589537"/>
      <inertia ixx="5.98595838e-05" ixy="0" ixz="0" iyy="8.07897752e-05" iyz="0" izz="2.88553229e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="visual.obj" scale="1 1 1"/></geometry>
      <material name="tap_colour"><color rgba="0.75 0.76 0.78 1"/></material>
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
  </link>
</robot>

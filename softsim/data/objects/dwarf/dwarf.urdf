<?xml version="1.0"?>
<!-- Written by softsim.world.mesh_import; regenerate instead of editing. -->
<robot name="dwarf">
  <link name="base">
    <contact>
      <lateral_friction value="0.65"/>
      <spinning_friction value="0.001"/>
      <rolling_friction value="0"/>
    </contact>
    <inertial>
      <origin xyz="0.000303111018 4.53062718e-13 0.0323912721" rpy="-1.73286262e-12 0.011984144 -1.15208255e-12"/>
      <mass value="0.0942794705"/>
      <inertia ixx="6.22967514e-05" ixy="0" ixz="0" iyy="6.26295718e-05" iyz="0" izz="1.60222812e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="visual.obj" scale="1 1 1"/></geometry>
      <material name="dwarf_colour"><color rgba="0.75 0.15 0.12 1"/></material>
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
  </link>
</robot>

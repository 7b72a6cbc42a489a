<?xml version="1.0"?>
<!-- Written by softsim.world.mesh_import; regenerate instead of editing. -->
<robot name="lion">
  <link name="base">
    <contact>
      <lateral_friction value="0.65"/>
      <spinning_friction value="0.001"/>
      <rolling_friction value="0"/>
    </contact>
    <inertial>
      <origin xyz="0.00742392026 -1.04235414e-13 0.0396794014" rpy="-1.69099572e-10 -0.400805962 -8.56041975e-12"/>
      <mass value="0.131282195"/>
      <inertia ixx="3.87257332e-05" ixy="0" ixz="0" iyy="0.000114154605" iyz="0" izz="0.000101098864"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="visual.obj" scale="1 1 1"/></geometry>
      <material name="lion_colour"><color rgba="0.85 0.62 0.25 1"/></material>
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
  </link>
</robot>

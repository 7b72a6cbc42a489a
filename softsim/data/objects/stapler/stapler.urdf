<?xml version="1.0"?>
<!-- Written by softsim.world.mesh_import; regenerate instead of editing. -->
<robot name="stapler">
  <link name="base">
    <contact>
      <lateral_friction value="0.55"/>
      <spinning_friction value="0.001"/>
      <rolling_friction value="0"/>
    </contact>
    <inertial>
      <origin xyz="-0.00122903159 -1.14929656e-20 0.0214368701" rpy="-1.66755185e-16 -0.0422062172 6.99056775e-18"/>
      <mass value="0.100761883"/>
      <inertia ixx="2.52187599e-05" ixy="0" ixz="0" iyy="0.000127336714" iyz="0" izz="0.000114358754"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="visual.obj" scale="1 1 1"/></geometry>
      <material name="stapler_colour"><color rgba="0.12 0.12 0.14 1"/></material>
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
  </link>
</robot>

<?xml version="1.0"?>
<!--
  The xacro twin of pneunet3.yaml: xArm 6 from pybullet_data, a disc palm of 58 mm radius, three bend-only
  PneuNet fingers 120 deg apart, one channel each. softsim passes the arguments pybullet_data and
  softsim_xacro. Compile with: softsim compile descriptions/pneunet3.urdf.xacro
  The bending map is read from calibration/pneunet_default.yaml, as in the YAML twin.
-->
<robot name="pneunet3" xmlns:xacro="http://www.ros.org/wiki/xacro" xmlns:softsim="https://softsim.dev/ns/urdf/1">
  <xacro:arg name="pybullet_data" default=""/>
  <xacro:arg name="softsim_xacro" default="softsim.xacro"/>
  <xacro:include filename="$(arg softsim_xacro)"/>

  <xacro:property name="calibration" value="${xacro.load_yaml('calibration/pneunet_default.yaml')}"/>
  <xacro:property name="bending_model" value="${calibration['model']}"/>
  <xacro:property name="bending_parameters" value="${' '.join([str(float(c)) for c in calibration['parameters']])}"/>
  <xacro:softsim_channel name="ch0" max_pressure_pa="60000" lag_s="0.05" model="${bending_model}" parameters="${bending_parameters}"/>
  <xacro:softsim_channel name="ch1" max_pressure_pa="60000" lag_s="0.05" model="${bending_model}" parameters="${bending_parameters}"/>
  <xacro:softsim_channel name="ch2" max_pressure_pa="60000" lag_s="0.05" model="${bending_model}" parameters="${bending_parameters}"/>

  <xacro:include filename="$(arg pybullet_data)/xarm/xarm6_robot.urdf"/>

  <xacro:property name="palm_height" value="0.02"/>
  <xacro:softsim_palm_cylinder flange="link6" radius="0.058" height="${palm_height}" mass="0.12"/>

  <xacro:softsim_finger name="f0" angle="0.0" radius="0.048" palm_height="${palm_height}" channel="ch0"/>
  <xacro:softsim_finger name="f1" angle="${2 * pi / 3}" radius="0.048" palm_height="${palm_height}" channel="ch1"/>
  <xacro:softsim_finger name="f2" angle="${4 * pi / 3}" radius="0.048" palm_height="${palm_height}" channel="ch2"/>
</robot>

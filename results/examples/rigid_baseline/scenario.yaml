# inputs sha256 a9bc06f2de2363182e25c167587cb883f1595128206ef8b26612b03529f9807b: robot, objects, softsim and pybullet; --resume needs the same
name: rigid_baseline
seed: 2024
trials_per_object: 20
robot:
  description: ../../../descriptions/pneunet3.yaml
  overrides: {segments: 1, dofs: null, joint_placement: ends, finger_radius_m: 
      null, palm_radius_m: null}
  integrator: rigid
  dt_s: 0.004166666666666667
  substeps: 1
  rk4_tolerance_rad: 0.001
  solver_iterations: 10
  finger_friction: 1.0
  friction_anchor: true
  base_xyz_m: [0.0, 0.0, 0.0]
  max_joint_speed_fraction: 0.5
  max_joint_accel_rad_s2: 6.0
world:
  floor: true
  gravity_m_s2: 9.81
  conveyor:
    length_m: 1.0
    width_m: 0.2
    height_m: 0.1
    belt_speed_m_s: 0.1
    centre_xy_m: [0.0, 0.45]
    direction_xy: [1.0, 0.0]
    belt_friction: 1.0
  box:
    position_m: [0.4, 0.0, 0.005]
    inner_size_m: [0.2, 0.2, 0.08]
    wall_thickness_m: 0.005
    yaw_rad: 0.0
    friction: 0.6
objects:
- object: dwarf
  label: dwarf
  mass_kg: null
  friction: null
  mesh_scale: 1.0
  rest_rpy_rad: [0.0, 0.0, 0.0]
  yaw_rad: 0.0
  grasp_height_m: null
  grasp_offset_m: [0.0, 0.0]
  grasp_yaw_rad: 0.0
  pressure_pa: null
- object: tap
  label: tap
  mass_kg: null
  friction: null
  mesh_scale: 1.0
  rest_rpy_rad: [0.0, 0.0, 0.0]
  yaw_rad: 0.0
  grasp_height_m: null
  grasp_offset_m: [-0.021, 0.0]
  grasp_yaw_rad: 3.141592653589793
  pressure_pa: null
- object: rabbit
  label: rabbit
  mass_kg: null
  friction: null
  mesh_scale: 1.0
  rest_rpy_rad: [0.0, 0.0, 0.0]
  yaw_rad: 0.0
  grasp_height_m: null
  grasp_offset_m: [0.0, 0.0]
  grasp_yaw_rad: 1.5707963267948966
  pressure_pa: null
- object: stapler
  label: stapler
  mass_kg: null
  friction: null
  mesh_scale: 1.0
  rest_rpy_rad: [0.0, 0.0, 0.0]
  yaw_rad: 0.0
  grasp_height_m: null
  grasp_offset_m: [0.0, 0.0]
  grasp_yaw_rad: 1.5707963267948966
  pressure_pa: null
- object: lion
  label: lion
  mass_kg: null
  friction: null
  mesh_scale: 1.0
  rest_rpy_rad: [0.0, 0.0, 0.0]
  yaw_rad: 0.0
  grasp_height_m: null
  grasp_offset_m: [0.0, 0.0]
  grasp_yaw_rad: 1.5707963267948966
  pressure_pa: null
schedule: {start_distance_m: 0.45, station_distance_m: 0.5, order: round_robin}
task: {approach_clearance_m: 0.04, tip_below_grasp_m: 0.02, min_tip_height_m: 
    0.006, lift_clearance_m: 0.1, transfer_height_m: 0.35, place_xy_m: null, 
    release_tip_height_m: 0.04, retreat_height_m: 0.1, pressure_pa: 45000.0, 
    pressure_ramp_s: 0.4, grasp_settle_s: 0.6, release_s: 0.8, end_settle_s: 0.8,
  min_segment_s: 0.4, lift_clear_m: 0.02, place_tolerance_m: 0.004}
randomisation: {lateral_m: 0.005, along_m: 0.0, yaw_rad: 0.1, mass_fraction: 0.1,
  friction_fraction: 0.1, belt_speed_fraction: 0.1, pressure_fraction: 0.05}
logging: {mcap_trials: 3, sample_rate_hz: 30.0}

# The default task (conveyor_pick_place.yaml) with a rigid gripper of the same geometry, to show
# what compliance buys: each finger one rigid jaw hinged at its root (one segment, its joint at
# the root), servoed to the calibrated bend and stalling, where something blocks it, at the
# moment the soft finger's root exerts at full pressure (integrator: rigid).
name: rigid_baseline
seed: 2024
trials_per_object: 20
robot:
  description: ../descriptions/pneunet3.yaml
  integrator: rigid   # each finger's one joint servoed to its rest angle
  overrides: {segments: 1, joint_placement: ends}
  dt_s: 0.004166666666666667
  solver_iterations: 10
  finger_friction: 1.0
world:
  conveyor: {length_m: 1.0, width_m: 0.2, height_m: 0.1, belt_speed_m_s: 0.1, centre_xy_m: [0.0, 0.45]}
  box: {position_m: [0.4, 0.0, 0.005], inner_size_m: [0.2, 0.2, 0.08]}
objects:
  - {object: dwarf}
  - {object: tap, grasp_yaw_rad: 3.141592653589793, grasp_offset_m: [-0.021, 0.0]}   # spout in a gap, grasp the column
  - {object: rabbit, grasp_yaw_rad: 1.5707963267948966}    # long axis across finger 0
  - {object: stapler, grasp_yaw_rad: 1.5707963267948966}
  - {object: lion, grasp_yaw_rad: 1.5707963267948966}
schedule: {start_distance_m: 0.45, station_distance_m: 0.5, order: round_robin}
task:
  pressure_pa: 45000.0
  pressure_ramp_s: 0.4
  grasp_settle_s: 0.6
randomisation:
  lateral_m: 0.005
  yaw_rad: 0.1
  mass_fraction: 0.1
  friction_fraction: 0.1
  belt_speed_fraction: 0.1
  pressure_fraction: 0.05
logging: {mcap_trials: 3, sample_rate_hz: 30}

# The paper's task (conveyor_pick_place.yaml) at a coarser physics step, for sweeps that want
# speed over contact accuracy: about 1.5x faster per trial. Measured on 30 trials (docs/solver.md,
# the task trade-off): every object held, a held object creeps a median 1.0 mm in the palm
# (0.6 mm at 1/240 s) and the peak contact forces come out about 50 % higher (the fingers close in
# fewer, harder steps). Keep 1/240 s for forces and slip you mean to quote.
name: fast
seed: 2024
trials_per_object: 20
robot:
  description: ../descriptions/pneunet3.yaml
  integrator: scaled
  dt_s: 0.00625                 # 1/160 s instead of 1/240 s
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

# The paper's task with the rk4 integrator: each finger that touches nothing moves with its true
# inertia and damping (first bending frequency within 0.2 % of Euler-Bernoulli), and switches to
# the default's scaled scheme while it touches something, so grasps hold much as under the
# default: on this file's trials, trial 2's rabbit drops (a marginal grasp; 49/50 at 10 trials per
# object, where the default holds 50/50).
# For studies of how the fingers close (timing, overshoot), not for speed: measured on the quick
# scenario's 15 trials (docs/solver.md, the task trade-off), every object held, at about a fifth
# of the default's speed (0.21x in the last run: 1.6 against 7.6x real time, one worker, a slow
# hour; 0.15x in the run before, when rk4 still exponentiated all fingers at once).
name: true_dynamics
seed: 2024
trials_per_object: 4
robot:
  description: ../descriptions/pneunet3.yaml
  integrator: rk4
  dt_s: 0.004166666666666667    # 1/240 s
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
logging: {mcap_trials: 1, sample_rate_hz: 30}

# The contact model's two knobs against success, creep and speed: the physics step (1/240 s, the
# default, against 1/160 s, scenarios/fast.yaml) and the pads' friction anchors (docs/world.md,
# "Contact"). trials.csv has each trial's slip_m (creep in the palm), peak_contact_force_n and
# wall_time_s beside the parameter columns; raise trials_per_object for tighter intervals.
name: sweep_contact
scenario: quick.yaml
trials_per_object: 2
combine: grid
parameters:
  - path: robot.dt_s
    column: dt_s
    values: [0.004166666666666667, 0.00625]
  - path: robot.friction_anchor
    column: friction_anchor
    values: [true, false]

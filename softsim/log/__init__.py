"""softsim.log layer: per-trial MCAP logs that Foxglove opens, and reading them back.

- :mod:`softsim.log.mcap_log`: ``McapTrialLogger``, a trial observer writing one MCAP per trial.
- :mod:`softsim.log.mcap_read`: ``read_trial_log``, the same file back as arrays (for reports).
- :mod:`softsim.log.colour_scale`: the inner-force colour scale both of them use.
- :mod:`softsim.log.body_frames`: pybullet bodies as a tree of named frames with world poses.
- :mod:`softsim.log.protobuf_wire`: encoded message templates with slots, so a sample re-encodes little.
"""

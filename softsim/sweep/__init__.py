"""Design sweeps: vary description and scenario fields, run every point's trials on an executor.

- :mod:`softsim.sweep.spec`: the sweep file, its checks and its expansion into points;
- :mod:`softsim.sweep.points`: a point as a runnable task, and the pure trial function;
- :mod:`softsim.sweep.executors`: local processes or Ray tasks, as thin adapters;
- :mod:`softsim.sweep.runner`: the output folder (trials.csv, summary.csv, plots), resume, retries;
- :mod:`softsim.sweep.plots`: success per point and the two-parameter heat map.

Format and guarantees: ``docs/sweeps.md``.
"""

ALL_OBJECTS = "all"
"""The ``object`` of summary rows that pool every object of a point."""

"""softsim.report layer: the report of a results folder (``softsim report``).

- :mod:`softsim.report.document`: ``build_report``, the HTML / Markdown page and its PNGs.
- :mod:`softsim.report.figures`: one matplotlib figure per section.
- :mod:`softsim.report.statistics`: success rates with Wilson intervals, outcome counts.
- :mod:`softsim.report.results`: reading a results folder and bench CSVs.
- :mod:`softsim.report.snapshots`: ``SnapshotObserver`` (TinyRenderer frames of a trial), GIF.
- :mod:`softsim.report.sweep`: the sweep section (success, slip and cost per point).
"""

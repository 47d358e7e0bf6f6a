"""The closed sets of names the library and the CLI share (light: the CLI builds its
choices from them without importing the numerics)."""

from __future__ import annotations

GENERATOR_SHAPES = ("straight", "curved", "pick_place")
"""Plans ``mmtrack generate`` makes (:mod:`mmtrack.plan.generator`)."""
PLAN_FORMATS = ("csv", "yaml", "json")
"""Plan file formats (:mod:`mmtrack.plan.files`)."""
EXPORT_WHAT = ("commands", "errors", "summary", "all")
"""What ``mmtrack export`` writes (:mod:`mmtrack.jobs.export`)."""
EXPORT_FORMATS = ("hdf5", "csv", "json", "ros", "rosbag2", "rerun")
"""The formats ``mmtrack export`` writes."""
COMPARE_FORMATS = ("table", "csv", "json")
"""The formats ``mmtrack compare`` writes."""
FIGURE_FORMATS = ("png", "svg", "pdf")
"""The formats of ``mmtrack report``'s plots (:mod:`mmtrack.report.plots`)."""
PROGRESS_MODES = ("auto", "plain", "off")
"""``--progress``: a bar on a terminal, plain lines for logs, or nothing."""
NOTICE = 25
"""The ``logging`` level of what the user should see once without ``-v`` (between ``INFO``,
a stage, and ``WARNING``): e.g. a library being compiled for this machine on its first run."""

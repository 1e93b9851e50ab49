"""One package per teleoperation system, each holding everything of that system side by side:
its scenarios, local and remote sides, world and scene, models, estimation, metrics,
report, reproduction and bench entries.

- :mod:`.pointcloud`: point-cloud MMT (``xu_exploration``, ``xu_wave``);
- :mod:`.space`: catching and pushing a free-floating pod (``catching``, ``contact``).

A system uses the core (clock, messages, link, live, safety, codecs, config, results,
recorder) and the shared parts (sensors, devices and operators, workers), never another
system.
"""

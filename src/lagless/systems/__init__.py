"""One package per teleoperation system, each holding everything of that system side by side:
its scenarios, local and remote sides, world and scene, models, estimation, metrics,
report, reproduction and bench entries.

- :mod:`.direct`: direct bilateral teleoperation against a wall (``direct``);
- :mod:`.planar`: planar MMT from five information sources (``willaert_estimator``,
  ``willaert_bilateral``);
- :mod:`.pointcloud`: point-cloud MMT (``xu_exploration``, ``xu_wave``);
- :mod:`.space`: catching and pushing a free-floating pod (``catching``, ``contact``).

A system uses the core (clock, messages, link, live, safety, codecs, config, results,
recorder, the scenario contract) and the shared parts (sensors, devices and operators,
the Cartesian controller, workers), never another system. A fourth MMT system is a new
folder here, listed in :func:`lagless.scenarios.scenarios`.
"""

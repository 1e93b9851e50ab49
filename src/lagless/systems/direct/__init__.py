"""Direct bilateral teleoperation against a wall (position forward, force back): scenario
``direct``, the baseline that model mediation is measured against.

Read in this order: the scenario, its plan and its two halves (:mod:`.scenario`), the wall scene
(:mod:`.world`, ``scenes/wall.xml``), the robot site (:mod:`.remote`), the bench entries
(:mod:`.bench`). Its local side is the core's :class:`~lagless.local.LocalSide` with the
core's :class:`~lagless.local.DirectFeedback`.
"""

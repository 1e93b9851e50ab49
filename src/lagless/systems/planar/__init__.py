"""Planar model-mediated teleoperation from five information sources (Willaert et al., the
vision-augmented paper): scenarios ``willaert_estimator`` and ``willaert_bilateral``.

Read in this order:

- the scenarios: :mod:`.willaert`, their two halves (:mod:`.sides`) and the operator's
  scripts (:mod:`.script`), with their metrics and figures (:mod:`.report`);
- the world: the curved-surface scene (:mod:`.world`, ``scenes/curved_surface.xml``) with its
  compliant planar arm (:mod:`.arm_world`), the arm's kinematics and force control
  (:mod:`.arm_control`) and the head's stereo camera (:mod:`.stereo`);
- the remote side (:mod:`.remote`): the five information sources (:mod:`.sources`, the path
  of :mod:`.trajectory`, the stereo plane search of :mod:`.vision` in its worker process
  :mod:`.vision_worker`, with the RANSAC fit of :mod:`.ransac` and its textbook reference
  :mod:`.ransac_reference`), the reliability rules that select among them
  (:mod:`.selector`), and the hybrid force/position law of eq. (4) (:mod:`.hybrid`);
- the local side: the plane model (:mod:`.plane_model`) and its proxy (:mod:`.proxy`);
- the bench entries: :mod:`.bench`.
"""

"""The space system (catching and pushing a free-floating pod under delay, the space paper):
scenarios ``catching`` and ``contact``.

Read in this order:

- the scenarios: :mod:`.catching` and :mod:`.contact`, each a series of trials
  (:mod:`.trial`, set up by :mod:`.setup`), each trial its two halves (:mod:`.halves`) and,
  served live, a plan (:mod:`.trial_plan`); their metrics and figures (:mod:`.report`);
- the world: the air-bearing test-bed (:mod:`.world`, ``scenes/air_bearing_pod.xml``), its
  catch referee (:mod:`.referee`) and the ceiling camera's fiducial tracker
  (:mod:`.fiducial`);
- the remote side (:mod:`.remote`): the robot beside the pod, under its position servo
  (:mod:`.servo`), sending the tracked poses;
- the local side (:mod:`.pod_feedback`), built from the declared test-bed (:mod:`.cad`):
  the pod's state estimated from delayed poses
  (:mod:`.pod_state`), the pod model of eq. (1) (:mod:`.pod`) propagated over the delay
  (:mod:`.propagation`, with the integrators of :mod:`.integrators`), the local contact
  model (:mod:`.local_contact`), the switching rule of Fig. 3 (:mod:`.switching`), the
  virtual PHANToM (:mod:`.phantom`), the virtual fixtures (:mod:`.fixtures`) and the
  display (:mod:`.display`);
- the simulated operators: :mod:`.interceptor` (catching) and :mod:`.pusher` (contact);
- the bench entries: :mod:`.bench_propagation`, :mod:`.bench_catching`; the reproduction of
  Table I and Figs. 5-7: :mod:`.reproduce`.
"""

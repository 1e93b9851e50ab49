"""The point-cloud MMT system (Xu et al., point-cloud paper): scenarios ``xu_exploration`` and
``xu_wave``.

Read in this order:

- the scenarios: :mod:`.exploration` (``xu_exploration``), its plan (:mod:`.plan`), its two
  halves (:mod:`.sides`) and its metrics and figures (:mod:`.report`); the comparator
  ``xu_wave`` (:mod:`.wave_comparator`, its halves :mod:`.wave_halves`, :mod:`.wave_report`;
  its sides and wave variables are the shared couplings :mod:`lagless.couplings.wave_sides`
  and :mod:`lagless.couplings.wave`);
- the world: the book-and-plank scene (:mod:`.world`, ``scenes/book_and_plank.xml``) and the
  robot's ToF camera (:mod:`.tof`);
- the remote side (:mod:`.remote`): the ToF geometry pipeline (:mod:`.geometry`: the
  prefilters of :mod:`.depth_filters`, the self-filter of :mod:`.self_filter`, deprojection
  in :mod:`.deprojection`), stiffness and friction estimation (:mod:`.contact_properties`,
  on the surface of :mod:`.local_surface`), and the update controllers of Sec. III-F:
  eq. (8) and eq. (4) in :mod:`.transmission`, the JND trigger of eq. (9) in :mod:`.jnd`;
- the local side: the point-cloud model (:mod:`.cloud_model`) fed by the updates
  (:mod:`.cloud_feedback`), the 500 ms property blend (:mod:`.blend`), the friction-cone
  proxy (:mod:`.proxy`, with its brute-force oracle :mod:`.proxy_reference`) and the force
  protection and model shift (:mod:`.force_protection`);
- the bench entries: :mod:`.bench_codecs`, :mod:`.bench_proxy`, :mod:`.bench_exploration`;
  the reproduction of the paper's figures and tables: :mod:`.reproduce`.

The depth codecs are the core's (:mod:`lagless.codecs`).
"""

"""``lagless bench``: real-time factor and per-tick component costs, side by side.

It is a benchmark, not a test: numbers depend on the machine and on what else it runs.
Each figure is a median (and p99) over many samples, never one run.

The first table (:mod:`lagless.systems.direct.bench`) measures the ``direct`` scenario, our message
codec and the simulated link. The second (:mod:`lagless.systems.planar.bench`) measures the planar
MMT of the vision-augmented paper (``willaert_bilateral``) against the speed targets of its
issue: the RANSAC plane fit of a 40 x 20 px region beside the textbook
one-hypothesis-at-a-time loop
(:func:`~lagless.systems.planar.ransac_reference.fit_plane_reference`), one estimator step with
and without a camera frame, one plane-proxy render tick, and the scenario's real-time
factor. The frames are disparity images of the curved-surface scene, the arm touching it.
The third (:mod:`lagless.systems.pointcloud.bench_codecs`) measures the depth-map codecs of the point-cloud
MMT paper on real depth frames (160 x 120 8-bit as in the paper, and full-size 16-bit),
beside lossless H.264; the fourth (:mod:`lagless.systems.pointcloud.bench_proxy`) the
point-cloud proxy's render tick on a 19,200-point cloud beside a brute-force oracle, and
the KD-tree rebuild; the fifth (:mod:`lagless.systems.pointcloud.bench_exploration`) the
real-time factor of ``xu_exploration``; the sixth
(:mod:`lagless.systems.space.bench_propagation`) the space paper's propagated model per
2 ms sample at round-trip delays of 0.5, 2 and 10 s beside the straightforward
propagation, and (:mod:`lagless.systems.space.bench_catching`) the real-time factor of a
``catching`` trial beside the same trial with the paper's propagation loop; the last
(:mod:`lagless.bench.auth`) the cost of sealing and opening an authenticated packet.
Each module also prints its own table;
:mod:`lagless.bench.timing` holds the timing helpers they share.
"""

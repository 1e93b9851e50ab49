"""Bilateral couplings for delayed teleoperation, beside model mediation: the classic
delay-robust controllers, as shared parts a system's halves compose.

* :mod:`lagless.couplings.tdpa`: the time-domain passivity approach's one-port passivity
  observer and controller at the operator's port (Ryu and Hannaford).

Wave variables (:mod:`lagless.systems.pointcloud.wave_variables`) and the perceptual
deadband (:mod:`lagless.codecs.deadband`) are the other couplings lagless has so far.
"""

"""The bilateral couplings lagless compares with model mediation: the classic
delay-robust controllers, as shared parts a system's halves compose.

* :mod:`lagless.couplings.wave`: wave variables with impedance b (Niemeyer and Slotine), their
  transforms, filters and the wave energy; :mod:`lagless.couplings.wave_sides` puts them on
  an operator's and a robot's side.
* :mod:`lagless.couplings.tdpa`: the time-domain passivity approach's one-port passivity
  observer and controller at the operator's port (Ryu and Hannaford).
* :mod:`lagless.couplings.tdpa2`: its two-port form, with the energy each side puts in sent
  across the link and a passivity controller on each side (Artigas et al.).

The perceptual deadband with a zero-order hold (Hinterseer and Steinbach) is a codec,
:mod:`lagless.codecs.deadband`; which coupling a system's sides use is chosen by its scenario
(``direct``: :mod:`lagless.systems.direct.couplings`).
"""

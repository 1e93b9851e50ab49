"""The remote side's perceptual update trigger for physical properties (point-cloud paper, eq. (9)).

New estimates of the stiffness k and the friction coefficient µ are sent only when one of
them has changed, since the last *sent* values, by more than a just noticeable difference:

    update  if  |k_n - k_(n-1)| / k_n > Δk   or   |µ_n - µ_(n-1)| / µ_n > Δµ        (eq. (9))

with k_n, µ_n the candidate n-th update (the current estimates) and k_(n-1), µ_(n-1) the
last sent values. The change is relative to the *new* value k_n, as eq. (9) writes it. The
JNDs are Δk = 23 % (rigid contact, [34, 35] of the paper) and Δµ = 10 % (eq. (10): at a
constant normal force, the force JND). The comparison is strict: a change of exactly one
JND sends nothing.
"""

from __future__ import annotations

import math

from lagless.config import check_range
from lagless.errors import ConfigError

__all__ = ["JndTrigger"]


def _relative_change(new: float, last: float) -> float:
    """``|new - last| / new`` (eq. (9)); a change from nonzero to 0 is infinite, none is 0."""
    change = abs(new - last)
    if new == 0.0:
        return 0.0 if change == 0.0 else math.inf
    return change / abs(new)


class JndTrigger:
    """Eq. (9), point-cloud paper: whether new (k, µ) estimates are worth sending.

    k_jnd: Δk, the stiffness JND [-] (0.23); mu_jnd: Δµ, the friction JND [-] (0.10);
    k0, mu0: the values the local side starts with [N/m], [-] (k0 = 2000 N/m, µ0 = 0.15,
    Sec. III-E), which count as the first sent values, so the first estimates are compared
    with what the operator already feels.
    """

    def __init__(
        self, k_jnd: float = 0.23, mu_jnd: float = 0.10, *, k0: float = 2000.0, mu0: float = 0.15
    ) -> None:
        check_range("k_jnd [-]", k_jnd, 0.0, 10.0)
        check_range("mu_jnd [-]", mu_jnd, 0.0, 10.0)
        self.k_jnd = float(k_jnd)
        self.mu_jnd = float(mu_jnd)
        self._check(k0, mu0)
        self._k = float(k0)
        self._mu = float(mu0)

    @staticmethod
    def _check(k: float, mu: float) -> None:
        if not (math.isfinite(k) and k > 0.0):
            raise ConfigError(f"stiffness k [N/m] must be finite and > 0, got {k!r}")
        if not (math.isfinite(mu) and mu >= 0.0):
            raise ConfigError(f"friction coefficient mu [-] must be finite and >= 0, got {mu!r}")

    @property
    def last_sent(self) -> tuple[float, float]:
        """The last sent (k [N/m], µ [-]) (at first k0, µ0)."""
        return self._k, self._mu

    def should_send(self, k: float, mu: float) -> bool:
        """Eq. (9): whether the estimates k [N/m], µ [-] differ from the last sent values by more
        than a JND. Invalid estimates (non-finite, k <= 0, µ < 0) are never sent (safe fallback).
        """
        k, mu = float(k), float(mu)
        if not (math.isfinite(k) and k > 0.0 and math.isfinite(mu) and mu >= 0.0):
            return False
        return _relative_change(k, self._k) > self.k_jnd or _relative_change(mu, self._mu) > self.mu_jnd

    def sent(self, k: float, mu: float) -> None:
        """Record that (k [N/m], µ [-]) went out: later estimates are compared with these."""
        self._check(k, mu)
        self._k = float(k)
        self._mu = float(mu)

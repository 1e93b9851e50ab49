"""Test-wide settings."""

from hypothesis import settings

# No per-example deadline: the first example of a test may compile (or load from numba's
# cache) the kernels it calls, and this machine's timing is noisy; speed is measured by
# ``lagless bench``, not by the tests.
settings.register_profile("lagless", deadline=None)
settings.load_profile("lagless")

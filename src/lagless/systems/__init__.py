"""lagless.systems."""

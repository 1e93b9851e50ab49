"""lagless.systems.space."""

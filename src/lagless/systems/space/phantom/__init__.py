"""lagless.systems.space.phantom."""

"""The one-port passivity observer and controller (lagless.couplings.tdpa): with the published,
unbounded damper the observed energy, this sample's force included, is at or above zero at
every sample where the handle moves, whatever the forces and velocities (at rest nothing
can be dissipated, and a deficit is carried until it moves); a bounded damper carries what
it cannot dissipate; the force never exceeds the device's limit; and on ``direct``'s wall
at 0.5 s round trip it cuts the energy the operator's port generates by far (measured in
6 s: 12.6 J to 0.13 J; the 0.05 J stability tolerance is not reached yet)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.config import apply_overrides
from lagless.couplings.tdpa import AT_REST, OnePortPC, TdpaParams
from lagless.errors import ConfigError
from lagless.systems.direct.scenario import DirectScenario

vectors = st.lists(st.floats(-20.0, 20.0), min_size=3, max_size=3)
samples = st.lists(st.tuples(vectors, st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3)), max_size=200)


@settings(max_examples=300, deadline=None)
@given(samples)
def test_the_published_controller_keeps_the_observed_energy_at_or_above_zero(steps: list) -> None:
    pc = OnePortPC(0.001, TdpaParams(stable_damper=False))
    for force, velocity in steps:
        out = pc.step(np.array(force), np.array(velocity))
        assert np.isfinite(out).all()
        v = np.array(velocity)
        if float(v @ v) > AT_REST:
            assert pc.predicted >= -1e-9  # E(n) with this sample's force, eq. (PO) after (PC)


@settings(max_examples=100, deadline=None)
@given(samples, st.floats(0.5, 20.0))
def test_a_bounded_controller_stays_within_the_device_and_only_ever_dissipates(
    steps: list, limit: float
) -> None:
    pc = OnePortPC(0.001, TdpaParams(max_force=2.0), mass=0.3)
    for force, velocity in steps:
        out = pc.step(np.array(force), np.array(velocity), limit)
        assert np.linalg.norm(out) <= limit + 1e-9
        assert pc.damping <= 0.3 / 0.001 + 1e-9
    assert pc.dissipated >= -1e-12


def test_a_controller_at_rest_adds_nothing_and_bad_bounds_are_refused() -> None:
    pc = OnePortPC(0.001)
    assert (pc.step(np.array([1.0, 0.0, 0.0]), np.zeros(3)) == [1.0, 0.0, 0.0]).all()
    with pytest.raises(ConfigError, match="min_speed"):
        TdpaParams(min_speed=-1.0)
    with pytest.raises(ValueError, match="period"):
        OnePortPC(0.0)


def test_on_the_wall_the_controller_cuts_the_generated_energy_by_far() -> None:
    scenario = DirectScenario()
    runs = {
        coupling: scenario.run(
            apply_overrides(scenario.default_config(), ["delay=0.5", "duration=6", f"coupling={coupling}"])
        ).metrics
        for coupling in ("direct", "tdpa1")
    }
    print({c: round(float(m["energy_generated_J"]), 4) for c, m in runs.items()})
    assert runs["direct"]["energy_generated_J"] > 1.0
    assert runs["tdpa1"]["energy_generated_J"] < runs["direct"]["energy_generated_J"] / 20
    assert runs["tdpa1"]["mean_contact_force_N"] > 1.0  # it still reaches and presses the wall

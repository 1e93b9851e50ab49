"""Fig. 3's switching between the propagated and the local model, as a state machine."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from lagless.errors import ConfigError
from lagless.systems.space.switching import ActiveModel, ModelSwitch

P, L = ActiveModel.PROPAGATED, ActiveModel.LOCAL


def _run(switch: ModelSwitch, contacts: list[bool], dt: float = 0.002) -> list[tuple[ActiveModel, bool]]:
    return [tuple(switch.update(k * dt, c)) for k, c in enumerate(contacts)]  # type: ignore[misc]


def test_free_space_shows_the_propagated_model() -> None:
    assert all(step == (P, False) for step in _run(ModelSwitch(1.0), [False] * 100))


def test_contact_switches_to_the_local_model_once_with_a_reset() -> None:
    steps = _run(ModelSwitch(1.0), [False] * 5 + [True] * 20)
    assert steps[4] == (P, False)
    assert steps[5] == (L, True)  # the switch resets the local model to the propagated state
    assert all(step == (L, False) for step in steps[6:])


def test_back_to_propagated_only_a_round_trip_after_contact_ends() -> None:
    dt, round_trip = 0.002, 0.5
    contacts = [True] * 10 + [False] * 400
    steps = _run(ModelSwitch(round_trip), contacts, dt)
    released = 10 * dt
    for k, (model, _) in enumerate(steps[10:], 10):
        expected = P if k * dt - released >= round_trip - 1e-12 else L
        assert model is expected, k


def test_a_new_contact_within_the_round_trip_keeps_the_local_model_and_restarts_the_wait() -> None:
    dt = 0.01
    contacts = [True] * 5 + [False] * 50 + [True] * 5 + [False] * 150
    switch = ModelSwitch(1.0)
    steps = _run(switch, contacts, dt)
    assert switch.switches == 1  # no second reset: the local model was still on
    assert all(m is L for m, _ in steps[5:160])  # 1 s after the second contact ended
    assert steps[-1][0] is P


@given(st.lists(st.booleans(), min_size=1, max_size=300), st.floats(0.0, 0.5))
def test_the_reset_happens_exactly_at_each_switch_into_contact(
    contacts: list[bool], round_trip: float
) -> None:
    steps = _run(ModelSwitch(round_trip), contacts)
    previous = P
    for (model, reset), contact in zip(steps, contacts, strict=True):
        assert reset == (previous is P and model is L)
        if contact:
            assert model is L  # contact is always felt through the local model
        previous = model


def test_a_bad_delay_is_refused() -> None:
    with pytest.raises(ConfigError, match="round_trip"):
        ModelSwitch(-1.0)

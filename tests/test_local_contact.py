"""The local environment model with contact mechanics (lagless.systems.space.local_contact)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.systems.space.local_contact import ContactLaw, LocalContactModel, PodShape
from lagless.systems.space.pod import PodParams

DT = 0.002
FAR = np.array((1.0, 1.0, 0.05))  # the end effector out of reach


def _model() -> LocalContactModel:
    return LocalContactModel(PodParams(), ContactLaw(), PodShape())


def test_free_drift_follows_eq_1() -> None:
    model = _model()
    pod = PodParams()
    model.reset((0.0, 0.0, 0.0, 0.3, -0.1, 0.0))
    for _ in range(500):  # 1 s
        step = model.step(DT, FAR, (0.0, 0.0, 0.0))
        assert step.contacts == 0 and not step.force_on_effector.any()
    t = 500 * DT
    expected = np.array((0.3 * t + 0.5 * pod.ax * t**2, -0.1 * t + 0.5 * pod.ay * t**2))
    assert np.allclose(step.state[:2], expected, atol=1e-9)


def test_a_push_moves_the_pod_and_momentum_balances() -> None:
    model = _model()
    model.reset(np.zeros(6))
    half = PodShape().pod_half[0] + PodShape().effector_half[0]
    impulse = np.zeros(3)
    x = -half - 0.002
    for _ in range(300):
        x += 0.1 * DT  # the effector moving in +x at 0.1 m/s
        step = model.step(DT, (x, 0.0, 0.05), (0.1, 0.0, 0.0))
        impulse += -step.force_on_effector * DT  # the force on the pod
    velocity = step.state[3]  # body x = world x (no turn: a centred push)
    assert velocity > 0.05
    assert abs(step.state[2]) < 1e-4  # centred: (almost) no turn
    assert abs(impulse[0] - PodParams().mass * velocity) < 0.02 * PodParams().mass * velocity


def test_a_flat_face_touches_at_several_points_and_an_offset_push_turns_the_pod() -> None:
    model = _model()
    model.reset(np.zeros(6))
    half = PodShape().pod_half[0] + PodShape().effector_half[0]
    step = model.step(DT, (-half + 0.001, 0.0, 0.05), (0.0, 0.0, 0.0))
    assert step.contacts >= 2  # multi-point contact
    assert step.force_on_effector[0] < 0.0  # the pod pushes back
    model.reset(np.zeros(6))
    for _ in range(100):
        step = model.step(DT, (-half + 0.001, 0.05, 0.05), (0.0, 0.0, 0.0))  # off centre, +y
    assert step.state[5] < 0.0  # pushed in +x above its centre: it turns clockwise


def test_the_reset_state_carries_on_without_a_jump_and_bad_input_pushes_nothing() -> None:
    model = _model()
    state = np.array((0.1, -0.2, 0.3, 0.2, 0.05, 0.4))
    model.reset(state)
    step = model.step(1e-6, FAR, (0.0, 0.0, 0.0))
    assert np.allclose(step.state, state, atol=1e-6)
    held = model.step(DT, (np.nan, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert np.array_equal(held.state, step.state) and not held.force_on_effector.any()


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-0.25, 0.25),
    st.floats(-0.25, 0.25),
    st.floats(-math.pi, math.pi),
    st.floats(-math.pi, math.pi),
)
def test_the_bounding_circle_shortcut_never_changes_the_answer(
    dx: float, dy: float, yaw: float, face: float
) -> None:
    """``touching`` skips MuJoCo's collision when the shapes' bounding circles are apart; the
    answer is the one of the full check (the oracle: the shortcut disabled)."""
    shape = PodShape()
    fast = LocalContactModel(PodParams(), ContactLaw(), shape)
    oracle = LocalContactModel(PodParams(), ContactLaw(), shape)
    oracle._reach = math.inf  # always the full check
    state = np.array((dx, dy, yaw, 0.0, 0.0, 0.0))
    effector = np.array((0.0, 0.0, shape.height))
    assert fast.touching(state, effector, face) == oracle.touching(state, effector, face)

"""The bilateral couplings of ``direct`` on the wall: each against the property it promises
(passivity under any link, the deadband's packet savings and its force error), and the
two-port controllers' energy bounds on their own."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lagless.clock import TICK
from lagless.config import apply_overrides
from lagless.couplings.tdpa2 import MasterPC, SlavePC, TwoPortParams
from lagless.link import ChannelConfig
from lagless.operators import device_preset
from lagless.results import RunResult
from lagless.run import run_plan
from lagless.systems.direct.headline import headline_line, plot_headline, write_headline_table
from lagless.systems.direct.scenario import COUPLINGS, DirectConfig, direct_plan
from lagless.systems.direct.wall_model import WallEstimator, WallModelParams

_OMEGA6 = device_preset("omega6")
SAMPLE_LAG = TICK**2 * _OMEGA6.max_force**2 / _OMEGA6.mass
"""The most energy one sample can hide from an observer that settles it with the velocity it
led to [J]: the peak force acting over one tick while the velocity changes by
``F ΔT / m`` (0.72 mJ on the Omega.6, 12 N on 0.2 kg)."""
EPSILON = 3 * SAMPLE_LAG
"""[J]: the energy the operator's port may show generated and count as passive: three samples'
settlement lag (under jitter the force can step at the peak on consecutive samples; the
published two-port measured up to 1.1 mJ)."""


def _run(settings_: list[str], link: ChannelConfig | None = None, seed: int = 0) -> dict[str, object]:
    config = apply_overrides(DirectConfig(), settings_)
    plan = direct_plan()
    if link is not None:
        plan = dataclasses.replace(plan, link_configs=lambda config: (link, link))
    return run_plan(plan, config, seed=seed).metrics


def test_every_coupling_is_a_choice_of_direct() -> None:
    assert set(COUPLINGS) == {"direct", "wave", "tdpa1", "tdpa2", "deadband", "mmt"}
    with pytest.raises(ValueError, match="coupling"):
        apply_overrides(DirectConfig(), ["coupling=bogus"])


@pytest.fixture(scope="module")
def half_a_second_runs() -> dict[str, RunResult]:
    """Each coupling on the wall at a 0.5 s round trip, 6 s."""
    plan = direct_plan()
    return {
        c: run_plan(plan, apply_overrides(DirectConfig(), [f"coupling={c}", "delay=0.5", "duration=6"]))
        for c in COUPLINGS
    }


@pytest.fixture(scope="module")
def at_half_a_second(half_a_second_runs) -> dict[str, dict[str, object]]:
    """The metrics of :func:`half_a_second_runs`."""
    return {c: result.metrics for c, result in half_a_second_runs.items()}


def test_the_demo_headline_names_each_coupling_and_draws_them_all(half_a_second_runs, tmp_path) -> None:
    lines = {c: headline_line(c, {0.5: result.metrics}) for c, result in half_a_second_runs.items()}
    assert lines["direct"].startswith("direct position-force") and "0.5 s: UNSTABLE (" in lines["direct"]
    assert "0.5 s: stable, wall felt " in lines["mmt"] and "N/m" in lines["mmt"]
    rows = [(c, 0.5, result) for c, result in half_a_second_runs.items()]
    figure = plot_headline(rows, tmp_path / "headline.png")
    assert figure.stat().st_size > 20_000  # a 1650 x 462 px figure with six lines in each panel
    table = write_headline_table([(c, d, r.metrics) for c, d, r in rows], tmp_path / "headline.csv")
    lines_out = table.read_text().splitlines()
    assert lines_out[0].startswith("variant,delay_s,stable,") and len(lines_out) == 1 + len(COUPLINGS)


def test_direct_and_the_deadband_go_unstable_at_half_a_second(at_half_a_second) -> None:
    for coupling in ("direct", "deadband"):
        assert at_half_a_second[coupling]["stable"] is False
        assert at_half_a_second[coupling]["energy_generated_J"] > 1.0


def test_wave_tdpa2_and_model_mediation_stay_passive_at_half_a_second(at_half_a_second) -> None:
    for coupling in ("wave", "tdpa2", "mmt"):
        metrics = at_half_a_second[coupling]
        assert metrics["energy_generated_J"] <= EPSILON, coupling
        assert metrics["stable"] is True


def test_model_mediation_renders_a_stiff_wall_and_the_passive_couplings_a_soft_one(at_half_a_second) -> None:
    """Model mediation renders the wall and the robot's servo in series (1000 N/m here) at
    any delay; a wave channel feels like b / T and the two-port controller lets the handle
    sink."""
    mmt = at_half_a_second["mmt"]["felt_stiffness_N_per_m"]
    assert mmt is not None and 500.0 < mmt < 3000.0
    for soft in ("wave", "tdpa2"):
        felt = at_half_a_second[soft]["felt_stiffness_N_per_m"]
        assert felt is not None and felt < 0.2 * mmt, soft
    assert at_half_a_second["mmt"]["packet_rate_backward_hz"] < 50.0  # updates and a 10 Hz state


def test_the_deadband_cuts_the_packet_rate_and_holds_the_force_within_its_weber_fraction() -> None:
    plain = _run(["coupling=direct", "duration=6"])
    banded = _run(["coupling=deadband", "duration=6"])
    assert banded["stable"] is True
    assert banded["packet_rate_forward_hz"] < 0.25 * plain["packet_rate_forward_hz"]
    assert banded["packet_rate_backward_hz"] < 0.75 * plain["packet_rate_backward_hz"]
    assert banded["force_within_deadband_share"] == 1.0
    assert banded["max_contact_force_N"] == pytest.approx(plain["max_contact_force_N"], rel=0.3)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    coupling=st.sampled_from(["wave", "tdpa1", "tdpa2"]),
    delay=st.floats(0.0, 0.6),
    jitter=st.floats(0.0, 0.02),
    loss=st.floats(0.0, 0.3),
    outage=st.floats(0.5, 3.0),
)
def test_wave_and_both_tdpa_stay_passive_for_any_link(coupling, delay, jitter, loss, outage) -> None:
    """Any one-way delay, jitter, loss and a 0.3 s outage: the operator's port never
    gives out more than it took (within ε). The passivity controllers run with the published
    dampers, which carry the guarantee; the default bounded ones are checked below and in
    ``test_tdpa``."""
    link = ChannelConfig(delay=delay, jitter=jitter, loss=loss, outages=((outage, outage + 0.3),))
    published = {"wave": [], "tdpa1": ["tdpa.stable_damper=false"], "tdpa2": ["tdpa2.stable_damper=false"]}
    metrics = _run([f"coupling={coupling}", "duration=4", *published[coupling]], link)
    assert metrics["energy_generated_J"] <= EPSILON


def test_the_two_port_follows_a_position_jump_at_a_bounded_speed() -> None:
    """After an outage the received position jumps; followed in one tick, the jump stretched
    the robot's servo by energy the robot's port never observed, and the operator's port
    gave out 0.01 J (hypothesis found it: no delay, an outage at 1 s). Followed at
    ``max_command_speed`` the port sees it, and the loop stays passive."""
    link = ChannelConfig(delay=0.0, outages=((1.0, 1.3),))
    assert _run(["coupling=tdpa2", "duration=4"], link)["energy_generated_J"] <= EPSILON


def test_the_bounded_master_damper_stays_within_the_stability_tolerance_under_faults() -> None:
    """The default master damper is bounded at the moving mass per sample (no chatter at the
    device's peak); under jitter and an outage it cannot always dissipate the whole deficit
    at once. Measured on 20 random faulty links: up to 0.03 J generated on 4 of them, where
    the published damper generated none; within the 0.05 J tolerance of ``stable``."""
    for seed, (delay, jitter, loss, outage) in enumerate(
        [(0.378, 0.0103, 0.149, 1.12), (0.581, 0.0043, 0.202, 1.25), (0.567, 0.0181, 0.171, 0.864)]
    ):
        link = ChannelConfig(delay=delay, jitter=jitter, loss=loss, outages=((outage, outage + 0.3),))
        metrics = _run(["coupling=tdpa2", "duration=4"], link, seed=seed)
        assert metrics["stable"] is True, (delay, jitter, loss, outage)


# --- the two-port controllers on their own -----------------------------------------------------

vectors = st.lists(st.floats(-20.0, 20.0), min_size=3, max_size=3).map(np.array)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(vectors, vectors.map(lambda v: v / 40.0), st.floats(0.0, 0.01)), min_size=1, max_size=60
    )
)
def test_the_published_master_controller_never_gives_out_more_than_it_was_supplied(samples) -> None:
    """With the published (unbounded) damper, eq. (W) at every sample, up to what the
    controller could not foresee: each sample's force is settled with the velocity it led
    to, so the observer may lag by the force times the velocity's change, sample by sample
    (hypothesis found it: a force held at rest, then the handle moves)."""
    pc = MasterPC(0.001, params=TwoPortParams(stable_damper=False))
    supplied = unforeseen = 0.0
    last_shown, last_velocity = np.zeros(3), np.zeros(3)
    for force, velocity, report in samples:
        supplied += report
        pc.supply = supplied
        unforeseen += 0.001 * abs(float(last_shown @ (velocity - last_velocity)))
        shown = pc.step(force, velocity)
        assert np.isfinite(shown).all()
        given_now = max(float(shown @ velocity), 0.0) * 0.001
        assert pc.flow.out + given_now <= supplied + unforeseen + 1e-9
        last_shown, last_velocity = shown, velocity


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(vectors.map(lambda v: v / 40.0), vectors, st.floats(0.0, 0.01)), min_size=1, max_size=60
    )
)
def test_the_slave_controller_never_gives_out_more_than_it_was_supplied(samples) -> None:
    """The robot's port, unbounded and without a force floor, eq. (W) at every sample, up to
    what it could not foresee (each command settled with the force it met)."""
    pc = SlavePC(0.001, TwoPortParams(max_correction=0.0, min_force=0.0))
    supplied = unforeseen = 0.0
    last_command, last_force = np.zeros(3), np.zeros(3)
    for velocity, force, report in samples:
        supplied += report
        pc.supply = supplied
        unforeseen += 0.001 * abs(float(last_command @ (force - last_force)))
        command = pc.step(velocity, force)
        assert np.isfinite(command).all()
        given_now = max(-float(force @ command), 0.0) * 0.001
        assert pc.flow.out + given_now <= supplied + unforeseen + 1e-9
        last_command, last_force = command, force


# --- the wall model's estimator -----------------------------------------------------------------


def test_the_wall_estimator_recovers_the_face_and_the_stiffness_from_noisy_contact() -> None:
    rng = np.random.default_rng(3)
    params = WallModelParams()
    estimator = WallEstimator(params, (-1.0, 0.0, 0.0))
    face, k = 0.04, 1000.0
    model = None
    for depth in np.concatenate([np.linspace(0.0, 0.045, 400), np.full(300, 0.042)]):
        position = np.array([min(depth, face + 1e-5), 0.0, 0.0])  # the tool stops at the face
        force = np.array([-k * max(depth - face, 0.0), 0.0, 0.0]) + rng.normal(0.0, 0.02, 3)
        model = estimator.add(np.array([depth, 0.0, 0.0]), position, np.zeros(3), force)
    assert model is not None
    assert model.offset == pytest.approx(face, abs=5e-4)
    assert model.stiffness == pytest.approx(k, rel=0.1)
    assert np.allclose(model.normal, (-1.0, 0.0, 0.0), atol=0.05)

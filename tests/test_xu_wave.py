"""The ``xu_wave`` comparator: wave variables (passive under delay) with a Weber deadband on the
locally computed waves, on the book-and-plank exploration."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lagless.codecs.deadband import DeadbandCoder, deadband_exceeded
from lagless.config import apply_overrides, describe
from lagless.couplings.position_sides import POSITION_COUPLINGS, TwoPortRemoteSide
from lagless.couplings.wave import (
    WaveFilter,
    master_port,
    slave_pd_port,
    slave_port,
    wave_decode,
    wave_encode,
    wave_power,
)
from lagless.errors import ConfigError, DecodeError
from lagless.link import ChannelConfig, SimulatedLink
from lagless.messages import EnergyReport, Packet, WaveBackward, WaveForward, decode, encode, message_types
from lagless.scenarios import NONDETERMINISTIC_METRICS, STANDARD_METRICS, get_scenario
from lagless.systems.pointcloud.plan import POSITION_SCALE
from lagless.systems.pointcloud.wave_comparator import BOOK_COUPLINGS, XuWaveConfig
from lagless.systems.pointcloud.wave_halves import WaveRemoteHalf, position_params

SCENARIO = get_scenario("xu_wave")


def run(*settings: str, seed: int = 0):
    return SCENARIO.run(apply_overrides(SCENARIO.default_config(), list(settings)), seed=seed)


@pytest.fixture(scope="module")
def defaults(default_run):
    return default_run("xu_wave", 0)


# --- the scenario -----------------------------------------------------------------------------
def _band(values: np.ndarray, width: int = 100) -> np.ndarray:
    """``values`` minus their centred moving average over ``width`` samples: what oscillates
    faster than about 1000/width Hz."""
    kernel = np.ones(width) / width
    smooth = np.stack([np.convolve(c, kernel, mode="same") for c in values.T], axis=1)
    return (values - smooth)[width:-width]


def test_default_run_is_stable_with_bounded_force(defaults):
    m = defaults.metrics
    assert m["stable"] is True
    assert m["energy_generated_J"] <= 1e-3  # passive: the operator's port never gave energy back
    assert m["operator_energy_J"] > 0.0
    assert m["max_contact_force_N"] < 2.0 * 4.0  # within twice the press force
    assert m["max_operator_force_N"] <= 12.0 + 1e-9  # the omega6 preset's peak force
    s = defaults.series
    assert all(np.isfinite(v).all() for v in s.values())
    # no oscillation: what moves faster than ~10 Hz is small, and does not grow over the run
    fast = np.linalg.norm(_band(s["measured_force"]), axis=1)
    halves = np.array_split(fast, 2)
    # (the sensor's noise enters the slave's wave and comes back through the loop: jitter of
    # a few tenths of a newton, against a 4 N press)
    assert np.sqrt(np.mean(fast**2)) < 0.4
    assert np.sqrt(np.mean(halves[1] ** 2)) < 2.0 * np.sqrt(np.mean(halves[0] ** 2)) + 0.02
    handle = np.linalg.norm(_band(s["operator_velocity"]), axis=1)
    assert handle.max() < 0.01  # [m/s]


def test_deadband_cuts_the_packet_rate_and_the_slave_keeps_contact(defaults):
    m = defaults.metrics
    assert m["packet_rate_forward_hz"] < 1000.0
    assert m["packet_rate_backward_hz"] < 1000.0
    assert 0.0 < m["packet_rate_contact_hz"] < 1000.0
    assert m["contact_time_s"] > 5.0
    assert m["contact_fraction_pressing"] > 0.7
    # the rates are those of the link, and the per-second series adds up to them
    s = defaults.series
    assert s["sent_forward"][-1] == pytest.approx(m["packet_rate_forward_hz"] * 16.0)
    assert np.mean(s["packet_rate_backward"]) == pytest.approx(m["packet_rate_backward_hz"])
    # it is the deadband: without it, every tick sends once a wave moves (after 0.5 s forward,
    # 1 s backward)
    every = run("weber=0", "duration=3").metrics
    assert every["packet_rate_forward_hz"] > 800.0 and every["packet_rate_backward_hz"] > 600.0


def test_metrics_and_series(defaults):
    m = defaults.metrics
    for key in (
        *STANDARD_METRICS,
        "packet_rate_contact_hz",
        "energy_generated_J",
        "max_contact_force_N",
        "force_tracking_rms_N",
        "deadband_energy_forward_J",
        "deadband_energy_backward_J",
    ):
        assert key in m, key
    assert m["mean_latency_forward_s"] == pytest.approx(0.5)
    assert set(defaults.units) == set(defaults.series)
    names = {n.split("[")[0] for f in defaults.figures for p in f.panels for n in p.series}
    assert names <= set(defaults.series)
    assert {f.name for f in defaults.figures} >= {"position", "force", "packet_rate"}


def test_same_seed_same_run():
    first, second = run("duration=3", seed=5), run("duration=3", seed=5)
    fixed = {k: v for k, v in first.metrics.items() if k not in NONDETERMINISTIC_METRICS}
    assert fixed == {k: v for k, v in second.metrics.items() if k not in NONDETERMINISTIC_METRICS}
    for key, values in first.series.items():
        assert np.array_equal(values, second.series[key]), key
    other = run("duration=3", seed=6)
    assert not np.array_equal(first.series["measured_force"], other.series["measured_force"])


def test_parameters_are_declared_and_checked():
    names = {info.name for info in describe(XuWaveConfig())}
    for name in ("delay", "wave_impedance", "wave_impedance_xy", "weber", "deadband_floor", "wave_filter"):
        assert name in names
    with pytest.raises(ConfigError, match="weber"):
        XuWaveConfig(weber=1.5)
    with pytest.raises(ConfigError, match="controller, sensor"):
        XuWaveConfig(wave_force="both")


# --- the other couplings on the same path -----------------------------------------------------


@pytest.fixture(scope="module")
def at_one_second():
    """Each position-forward coupling on the book and plank at the default 1 s round trip."""
    return {c: run(f"coupling={c}") for c in POSITION_COUPLINGS}


def test_every_classic_coupling_is_a_choice_on_the_book_and_plank():
    assert set(BOOK_COUPLINGS) == {"wave", "direct", "tdpa1", "tdpa2", "deadband"}
    with pytest.raises(ConfigError, match="coupling"):
        XuWaveConfig(coupling="mmt")  # model mediation on this path is xu_exploration


def test_direct_and_the_deadband_go_unstable_and_the_passivity_controllers_do_not(at_one_second):
    for coupling in ("direct", "deadband"):
        metrics = at_one_second[coupling].metrics
        assert metrics["stable"] is False and metrics["energy_generated_J"] > 1.0, coupling
    assert at_one_second["tdpa2"].metrics["energy_generated_J"] <= 1e-3
    assert at_one_second["tdpa1"].metrics["stable"] is True
    for result in at_one_second.values():
        assert np.isfinite(result.series["display_force"]).all()
        assert np.abs(result.series["display_force"]).max() <= 12.0 + 1e-9  # the Omega.6's peak


def test_the_deadband_coupling_sends_fewer_packets_than_direct(at_one_second):
    plain, banded = at_one_second["direct"].metrics, at_one_second["deadband"].metrics
    assert banded["packet_rate_forward_hz"] < 0.6 * plain["packet_rate_forward_hz"]
    assert banded["packet_rate_backward_hz"] < 0.2 * plain["packet_rate_backward_hz"]


def test_only_the_wave_coupling_records_waves(at_one_second, defaults):
    assert {"wave_forward", "wave_backward", "hold_energy_forward"} <= set(defaults.series)
    for coupling, result in at_one_second.items():
        assert "wave_forward" not in result.series and "deadband_energy_forward_J" not in result.metrics
        assert {"robot_command", "sent_forward", "sent_backward"} <= set(result.series), coupling


def test_the_two_port_converts_energy_between_the_scaled_ports():
    """The robot moves POSITION_SCALE times the handle: its port's joules are worth
    force_scale / POSITION_SCALE at the operator's port, both ways."""
    config = apply_overrides(SCENARIO.default_config(), ["coupling=tdpa2", "force_scale=1.5"])
    assert position_params(config).energy_scale == pytest.approx(1.5 / POSITION_SCALE)
    link = SimulatedLink(ChannelConfig(), ChannelConfig(), np.random.default_rng(0))
    half = WaveRemoteHalf(config, link.remote, np.random.default_rng(1))
    side = half.remote
    assert isinstance(side, TwoPortRemoteSide)
    side.on_packet(Packet(0, 0.0, EnergyReport(3.0), 0))
    assert side.slave.supply == pytest.approx(3.0 / side.energy_scale)
    side.slave.flow.into = 2.0
    side.sense(0, 0.0)
    reports = [p.message for p in link.local.receive(1.0) if isinstance(p.message, EnergyReport)]
    assert reports and reports[-1].energy == pytest.approx(2.0 * side.energy_scale)


# --- the messages ------------------------------------------------------------------------------
finite = st.floats(-1e6, 1e6, allow_nan=False)
vec3 = st.tuples(finite, finite, finite)


@given(vec3, st.integers(0, 2**32 - 1), st.floats(0, 1e4))
def test_wave_messages_round_trip(wave, seq, t):
    for cls in (WaveForward, WaveBackward):
        packet = decode(encode(cls(wave), seq, t))
        assert packet.message == cls(wave) and packet.seq == seq and packet.send_time == t


def test_wave_message_ids_are_10_and_11_and_refuse_bad_payloads():
    types = message_types()
    assert types[10] is WaveForward and types[11] is WaveBackward
    assert {1, 2, 3, 4}.isdisjoint({WaveForward.TYPE_ID, WaveBackward.TYPE_ID})
    with pytest.raises(DecodeError, match="24"):
        WaveForward.from_payload(b"\0" * 23)
    with pytest.raises(DecodeError, match="non-finite"):
        WaveBackward.from_payload(np.array([0.0, np.nan, 1.0]).tobytes())


# --- the wave transformation -------------------------------------------------------------------
impedance = st.floats(0.01, 1000.0)
signal = st.floats(-100.0, 100.0)


@given(impedance, signal, signal)
def test_wave_transform_round_trip_and_power(b, velocity, force):
    u, v = wave_encode(b, velocity, force)
    back_velocity, back_force = wave_decode(b, u, v)
    assert back_velocity == pytest.approx(velocity, abs=1e-9 * (1 + abs(force) / b))
    assert back_force == pytest.approx(force, abs=1e-9 * (1 + b * abs(velocity)))
    assert wave_power(u, v) == pytest.approx(
        velocity * force, abs=1e-9 * (1 + b * velocity**2 + force**2 / b)
    )


@given(impedance, signal, signal, signal, st.booleans())
def test_the_ports_obey_the_wave_definition(b, velocity, wave, force, matched):
    f_m, u_m = master_port(b, velocity, wave)
    assert wave_encode(b, velocity, f_m) == pytest.approx((u_m, wave), abs=1e-6 * (1 + b))
    matching = b if matched else 0.0
    x_s, v_s = slave_port(b, wave, force, matching)
    assert wave_encode(b, x_s, force + matching * x_s) == pytest.approx((wave, v_s), abs=1e-6 * (1 + b))


@given(impedance, signal, st.floats(0, 1e4), st.floats(0, 1e3), signal, signal, st.booleans())
def test_the_pd_slave_port_solves_both_equations(b, u, k, d, error, velocity, matched):
    matching = b if matched else 0.0
    command, force, v = slave_pd_port(b, u, k, d, error, velocity, matching)
    assert force == pytest.approx(k * error + d * (command - velocity), rel=1e-9, abs=1e-6)
    x_s, v_s = slave_port(b, u, force, matching)
    assert (x_s, v_s) == pytest.approx((command, v), rel=1e-6, abs=1e-6)


def test_per_axis_impedance_is_a_diagonal_one():
    b = np.array([2.0, 10.0, 150.0])
    u, v = wave_encode(b, np.array([0.1, -0.2, 0.3]), np.array([1.0, 2.0, -3.0]))
    for axis in range(3):
        assert (u[axis], v[axis]) == pytest.approx(
            wave_encode(float(b[axis]), [0.1, -0.2, 0.3][axis], [1.0, 2.0, -3.0][axis])
        )
    with pytest.raises(ConfigError, match="> 0"):
        wave_encode(np.array([1.0, 0.0, 1.0]), 0.0, 0.0)
    with pytest.raises(ConfigError, match="> 0"):
        master_port(-1.0, 0.0, 0.0)


def _channel(b, velocity, force, delay, weber, matching=0.0):
    """The master and slave ports joined by a delay line of ``delay`` samples in each
    direction, each wave deadband coded: returns, per sample, the energy in at the master
    minus out at the slave, the waves in transit, and the energy the two holds added."""
    forward, backward = DeadbandCoder(weber, size=1), DeadbandCoder(weber, size=1)
    sent_u, sent_v = [0.0] * delay, [0.0] * delay  # what each receiver holds, delayed
    net = stored = hold = 0.0
    nets, storeds, holds = [], [], []
    for x_m, f_s in zip(velocity, force, strict=True):
        v_m = sent_v[-delay]  # the backward wave held at the master
        f_m, u_m = master_port(b, x_m, v_m)
        forward.update_inplace([u_m])
        sent_u.append(float(forward.last[0]))
        u_s = sent_u[-1 - delay]
        x_s, v_s = slave_port(b, u_s, f_s, matching)
        backward.update_inplace([v_s])
        sent_v.append(float(backward.last[0]))
        net += x_m * f_m - x_s * (f_s + matching * x_s)
        hold += 0.5 * (sent_u[-1] ** 2 - u_m**2) + 0.5 * (sent_v[-1] ** 2 - v_s**2)
        stored = 0.5 * sum(w * w for w in sent_u[-delay:]) + 0.5 * sum(w * w for w in sent_v[-delay:])
        nets.append(net)
        storeds.append(stored)
        holds.append(hold)
    return np.array(nets), np.array(storeds), np.array(holds)


samples = arrays(np.float64, st.integers(1, 80), elements=st.floats(-10.0, 10.0))


@settings(max_examples=60, deadline=None)
@given(impedance, samples, st.integers(1, 15), st.floats(0.0, 0.5), st.booleans())
def test_wave_channel_energy_balance(b, velocity, delay, weber, matched):
    force = np.cos(np.arange(len(velocity)) * 0.7) * 5.0  # any slave force
    net, stored, hold = _channel(b, velocity, force, delay, weber, b if matched else 0.0)
    scale = 1e-9 * (1.0 + np.max(np.abs(stored)) + np.max(np.abs(hold)))
    # energy in at the master = energy out at the slave + stored in transit - added by the holds
    np.testing.assert_allclose(net, stored - hold, atol=scale * len(velocity))


@settings(max_examples=60, deadline=None)
@given(impedance, samples, st.integers(1, 15))
def test_a_delayed_wave_channel_is_passive(b, velocity, delay):
    force = np.sin(np.arange(len(velocity)) * 1.3) * 3.0
    net, stored, hold = _channel(b, velocity, force, delay, weber=0.0)
    assert np.all(hold == 0.0)
    assert np.all(net >= -1e-9 * (1.0 + stored))  # what went in never falls below what came out


@given(st.floats(0.0, 100.0), arrays(np.float64, st.integers(1, 200), elements=st.floats(-10.0, 10.0)))
def test_the_wave_filter_never_adds_energy(cutoff, x):
    wave_filter = WaveFilter(cutoff, 1e-3, size=1)
    y = np.array([wave_filter.step_inplace(np.array([value]))[0] for value in x])
    assert np.sum(y * y) <= np.sum(x * x) * (1 + 1e-9) + 1e-12


# --- the deadband coder ------------------------------------------------------------------------
def test_deadband_sends_only_what_leaves_the_weber_band():
    coder = DeadbandCoder(0.25)
    assert not coder.update_inplace([0.0, 0.0, 0.0])  # both ends start at zero
    assert coder.update_inplace([4.0, 0.0, 0.0])  # any change from zero leaves the band
    assert not coder.update_inplace([5.0, 0.0, 0.0])  # |change| = 1 = 0.25 * 4: not more
    assert not coder.update_inplace([3.0, 0.0, 0.0])
    assert coder.update_inplace([5.5, 0.0, 0.0])
    np.testing.assert_array_equal(coder.last, [5.5, 0.0, 0.0])
    assert not coder.update_inplace([5.5, 1.3, 0.0])  # isotropic: |change| = 1.3 < 1.375
    assert coder.update_inplace([5.5, 0.0, 1.4])
    assert not coder.update_inplace([np.nan, 0.0, 0.0])  # never sends a non-finite sample
    np.testing.assert_array_equal(coder.last, [5.5, 0.0, 1.4])
    assert (coder.sent, coder.offered) == (3, 8)


def test_deadband_floor_and_the_published_rule():
    coder = DeadbandCoder(0.1, floor=0.5)
    assert not coder.update_inplace([0.4, 0.0, 0.0])  # below the floor
    assert coder.update_inplace([0.6, 0.0, 0.0])
    assert not coder.update_inplace([1.0, 0.0, 0.0])  # 0.4 < max(0.06, 0.5)
    assert deadband_exceeded([1.1, 0, 0], [1.0, 0, 0], 0.05)
    assert not deadband_exceeded([1.1, 0, 0], [1.0, 0, 0], 0.2)
    assert not deadband_exceeded([1.1, 0, 0], [1.0, 0, 0], 0.05, floor=0.2)
    for bad in (-0.1, 1.0, float("nan")):
        with pytest.raises(ConfigError, match="weber"):
            DeadbandCoder(bad)
    with pytest.raises(ConfigError, match="floor"):
        DeadbandCoder(0.1, floor=-1.0)
    with pytest.raises(ConfigError, match="expected 3"):
        DeadbandCoder(0.1).update_inplace([1.0, 2.0])


@given(arrays(np.float64, (20, 3), elements=st.floats(-10.0, 10.0)), st.floats(0.0, 0.9), st.floats(0, 1))
def test_the_coder_follows_the_rule(samples, weber, floor):
    coder = DeadbandCoder(weber, floor)
    for x in samples:
        expected = deadband_exceeded(x, coder.last, weber, floor)
        assert coder.update_inplace(x) == expected
        if expected:
            np.testing.assert_array_equal(coder.last, x)

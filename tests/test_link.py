"""Tests of lagless.link: impairment statistics, determinism, endpoints and validation."""

from __future__ import annotations

import math
import struct
import zlib
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.errors import ConfigError, LinkError
from lagless.link import (
    Channel,
    ChannelConfig,
    ChannelStats,
    Endpoint,
    GilbertElliott,
    SimulatedLink,
)
from lagless.messages import OVERHEAD, OperatorCommand, RobotState

N = 20_000
DT = 0.001


def _payload(i: int, size: int) -> bytes:
    return i.to_bytes(4, "big") + bytes(size - 4)


def _run(
    config: ChannelConfig, n: int = N, seed: int = 0, size: int = 32
) -> tuple[Channel, list[int], np.ndarray]:
    """Send n packets, one per ms; return the channel, the indices delivered in arrival
    order and their arrival times [s]."""
    ch = Channel(config, np.random.default_rng(seed))
    for i in range(n):
        ch.send(_payload(i, size), i * DT)
    out = ch.deliver_timed(1e9)
    idx = [int.from_bytes(data[:4], "big") for _, data in out]
    return ch, idx, np.array([a for a, _ in out])


def _latency(idx: list[int], arrivals: np.ndarray) -> np.ndarray:
    return arrivals - np.array(idx) * DT


# -- delay and jitter ----------------------------------------------------------------------


def test_perfect_channel_delivers_at_the_same_tick() -> None:
    ch = Channel(ChannelConfig(), np.random.default_rng(0))
    ch.send(b"abc", 0.005)
    assert ch.pending() == 1
    assert ch.deliver(0.005) == [b"abc"]
    assert ch.pending() == 0
    assert ch.deliver(0.006) == []


def test_constant_delay_delivers_on_its_tick() -> None:
    ch = Channel(ChannelConfig(delay=0.05), np.random.default_rng(0))
    for k in range(200):
        ch.send(_payload(k, 8), k * DT)
        for data in ch.deliver(k * DT):
            assert int.from_bytes(data[:4], "big") == k - 50
    assert ch.pending() == 50
    assert ch.next_arrival() == pytest.approx(0.150 + 0.05)


def test_normal_jitter_mean_and_std() -> None:
    ch, idx, arr = _run(ChannelConfig(delay=0.05, jitter=0.005))
    lat = _latency(idx, arr)
    assert len(lat) == N
    assert abs(lat.mean() - 0.05) < 3e-4
    assert lat.std() == pytest.approx(0.005, rel=0.05)
    assert np.allclose(np.sort(ch.stats.latencies), np.sort(lat))


def test_uniform_jitter_range() -> None:
    _, idx, arr = _run(ChannelConfig(delay=0.05, jitter=0.01, jitter_distribution="uniform"))
    lat = _latency(idx, arr)
    assert lat.min() >= 0.04 - 1e-9 and lat.max() <= 0.06 + 1e-9
    assert lat.min() < 0.0401 and lat.max() > 0.0599
    assert lat.std() == pytest.approx(0.01 / math.sqrt(3), rel=0.05)


@pytest.mark.parametrize(("distribution", "mean_extra"), [("exponential", 0.004), ("pareto", 0.004 / 2)])
def test_one_sided_jitter(distribution: str, mean_extra: float) -> None:
    cfg = ChannelConfig(delay=0.05, jitter=0.004, jitter_distribution=distribution)
    _, idx, arr = _run(cfg)
    lat = _latency(idx, arr)
    assert lat.min() >= 0.05 - 1e-9
    assert lat.mean() == pytest.approx(0.05 + mean_extra, rel=0.02)


def test_negative_total_delay_is_clipped() -> None:
    _, idx, arr = _run(ChannelConfig(delay=0.001, jitter=0.01), n=2000)
    lat = _latency(idx, arr)
    assert lat.min() >= -1e-12
    assert np.count_nonzero(lat < 1e-12) > 100


def test_delay_profile_is_followed() -> None:
    profile = ((2.0, 0.02), (10.0, 0.2), (15.0, 0.1))
    _, idx, arr = _run(ChannelConfig(delay=5.0, delay_profile=profile))
    send = np.array(idx) * DT
    expected = np.interp(send, [p[0] for p in profile], [p[1] for p in profile])
    assert np.allclose(arr - send, expected, atol=1e-9)
    assert (arr - send)[send < 2.0].max() == pytest.approx(0.02)
    assert (arr - send)[send > 15.0].min() == pytest.approx(0.1)


# -- loss, duplication, reordering ---------------------------------------------------------


def test_iid_loss_rate() -> None:
    ch, idx, _ = _run(ChannelConfig(loss=0.1))
    assert ch.stats.lost_random == N - len(idx)
    assert ch.stats.lost_random / N == pytest.approx(0.1, abs=0.01)
    assert ch.stats.summary(N * DT)["loss_rate"] == pytest.approx(0.1, abs=0.01)


def test_gilbert_elliott_burst_length() -> None:
    ge = GilbertElliott(p_good_to_bad=0.02, p_bad_to_good=0.25)
    ch, idx, _ = _run(ChannelConfig(burst=ge))
    lost = np.ones(N, dtype=bool)
    lost[idx] = False
    edges = np.diff(np.concatenate(([0], lost.astype(int), [0])))
    bursts = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    assert bursts.size > 200
    assert bursts.mean() == pytest.approx(1 / ge.p_bad_to_good, abs=0.6)
    assert lost.mean() == pytest.approx(ge.mean_loss, abs=0.015)
    assert ch.stats.lost_burst == lost.sum() and ch.stats.lost_random == 0


def test_duplication_rate() -> None:
    ch, idx, arr = _run(ChannelConfig(delay=0.02, jitter=0.002, duplicate=0.05))
    s = ch.stats
    assert s.duplicated / N == pytest.approx(0.05, abs=0.006)
    assert len(idx) == N + s.duplicated == s.delivered_packets
    assert s.delivered_duplicates == s.duplicated
    assert s.summary(N * DT)["loss_rate"] == 0.0
    copies = np.bincount(idx, minlength=N)
    assert set(copies.tolist()) == {1, 2}
    # a copy has its own jitter: the two arrivals of a duplicated packet differ
    twice = np.flatnonzero(copies == 2)[0]
    assert len({a for a, i in zip(arr, idx, strict=True) if i == twice}) == 2


def test_jitter_reorders_unless_fifo() -> None:
    _, idx, _ = _run(ChannelConfig(delay=0.05, jitter=0.005))
    assert np.count_nonzero(np.diff(idx) < 0) > 1000
    _, idx, arr = _run(ChannelConfig(delay=0.05, jitter=0.005, fifo=True, duplicate=0.05))
    assert np.all(np.diff(idx) >= 0)
    assert np.all(np.diff(arr) >= 0)
    assert _latency(idx, arr).mean() > 0.05


def test_reorder_holds_back_packets() -> None:
    cfg = ChannelConfig(delay=0.01, reorder=0.1, reorder_delay=0.005)
    ch, idx, arr = _run(cfg)
    assert ch.stats.reordered / N == pytest.approx(0.1, abs=0.01)
    assert np.count_nonzero(np.diff(idx) < 0) > 0.05 * N
    assert set(np.round(_latency(idx, arr), 9).tolist()) == {0.01, 0.015}
    _, idx, _ = _run(ChannelConfig(delay=0.01, reorder=0.1, reorder_delay=0.005, fifo=True))
    assert np.all(np.diff(idx) >= 0)


# -- bandwidth and outages -----------------------------------------------------------------


def test_bandwidth_limit_and_queueing() -> None:
    size = 125  # 1000 bits
    bw = 500_000.0  # half the offered 1 Mbit/s
    cfg = ChannelConfig(delay=0.01, bandwidth_bps=bw, queue_limit_s=0.2)
    ch, idx, arr = _run(cfg, n=5000, size=size)
    _, bits = ch.stats.delivered_bits_per_second(6.0)
    assert bits.max() <= bw + 8 * size
    assert bits[1:5].min() > 0.95 * bw
    lat = _latency(idx, arr)
    assert lat[:10].max() < lat[-10:].min()
    assert lat.max() == pytest.approx(0.01 + 0.2 + 0.002, abs=0.003)
    assert ch.stats.dropped_queue / 5000 == pytest.approx(0.5, abs=0.05)
    # under the limit nothing queues: delay plus serialisation only
    ch, idx, arr = _run(ChannelConfig(delay=0.01, bandwidth_bps=2e6), n=5000, size=size)
    assert ch.stats.dropped_queue == 0
    assert np.allclose(_latency(idx, arr), 0.01 + 1000 / 2e6)


def test_outages_drop_everything_sent_inside() -> None:
    cfg = ChannelConfig(delay=0.3, outages=((1.0, 2.0), (3.0, 3.5)))
    ch, idx, _ = _run(cfg, n=5000)
    send = np.array(idx) * DT
    inside = ((send >= 1.0 - 1e-9) & (send < 2.0 - 1e-9)) | ((send >= 3.0) & (send < 3.5))
    assert not inside.any()
    assert ch.stats.lost_outage == 1500
    assert len(idx) == 3500


# -- determinism and independence ----------------------------------------------------------

_ALL = ChannelConfig(
    delay=0.03,
    jitter=0.004,
    loss=0.05,
    burst=GilbertElliott(0.01, 0.3),
    duplicate=0.02,
    reorder=0.02,
    reorder_delay=0.01,
    bandwidth_bps=2e6,
)


def test_same_seed_same_deliveries() -> None:
    a = _run(_ALL, n=3000, seed=7)
    b = _run(_ALL, n=3000, seed=7)
    c = _run(_ALL, n=3000, seed=8)
    assert a[1] == b[1] and np.array_equal(a[2], b[2])
    assert a[1] != c[1]


def _backward_log(forward: ChannelConfig) -> list[tuple[float, bytes]]:
    link = SimulatedLink(forward, _ALL, np.random.default_rng(3))
    log: list[tuple[float, bytes]] = []
    for k in range(3000):
        link.forward.send(_payload(k, 16), k * DT)
        link.backward.send(_payload(k, 16), k * DT)
        link.forward.deliver(k * DT)
        log.extend(link.backward.deliver_timed(k * DT))
    return log


def test_directions_are_independent() -> None:
    base = _backward_log(ChannelConfig())
    assert base == _backward_log(ChannelConfig(loss=0.3))
    assert base == _backward_log(ChannelConfig(jitter=0.01, duplicate=0.5, delay=0.2))


def test_loss_does_not_change_jitter_draws() -> None:
    cfg = ChannelConfig(delay=0.05, jitter=0.005)
    _, idx0, arr0 = _run(cfg, n=3000)
    _, idx1, arr1 = _run(ChannelConfig(delay=0.05, jitter=0.005, loss=0.2), n=3000)
    when = dict(zip(idx0, arr0, strict=True))
    assert all(when[i] == a for i, a in zip(idx1, arr1, strict=True))


# -- endpoints -----------------------------------------------------------------------------


def test_endpoint_round_trip() -> None:
    link = SimulatedLink.symmetric(0.1, np.random.default_rng(0))
    assert isinstance(link.local, Endpoint) and isinstance(link.remote, Endpoint)
    cmd = OperatorCommand((0.1, 0.2, 0.3), (0.0, -1.0, 0.5), (1.0, 2.0, 3.0), enable=False)
    state = RobotState((1.0, 1.5, 2.0), (0.0, 0.0, 0.0), (-4.0, 0.0, 9.0))
    assert link.local.send(cmd, 0.0) == OVERHEAD + len(cmd.payload())
    assert link.local.send(cmd, 0.001) == OVERHEAD + len(cmd.payload())
    link.remote.send(state, 0.001)
    assert link.remote.receive(0.049) == []
    first = link.remote.receive(0.05)
    assert [(p.seq, p.send_time, p.message) for p in first] == [(0, 0.0, cmd)]
    (second,) = link.remote.receive(0.051)
    assert second.seq == 1 and second.size == OVERHEAD + len(cmd.payload())
    assert link.local.receive(0.050) == []
    (back,) = link.local.receive(0.051)
    assert back.message == state and back.seq == 0 and back.send_time == 0.001
    assert link.local.stats_out is link.forward.stats is link.remote.stats_in
    assert link.local.stats_in is link.backward.stats is link.remote.stats_out
    assert link.forward.stats.delivered_packets == 2 and link.backward.stats.sent_packets == 1


@settings(max_examples=200, deadline=None)
@given(garbage=st.binary(max_size=300))
def test_garbage_is_counted_never_raised(garbage: bytes) -> None:
    link = SimulatedLink.symmetric(0.0, np.random.default_rng(0))
    cmd = OperatorCommand((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    link.inject("forward", garbage, 0.0)
    link.local.send(cmd, 0.0)
    link.inject("backward", garbage, 0.0)
    received = link.remote.receive(0.0)
    assert [p.message for p in received] == [cmd]
    assert link.forward.stats.decode_errors == 1
    assert link.local.receive(0.0) == []
    assert link.backward.stats.decode_errors == 1


def test_valid_crc_with_bad_payload_is_counted() -> None:
    head = struct.pack("<2sBBIdI", b"LL", 1, OperatorCommand.TYPE_ID, 0, 0.0, 3)
    body = head + b"abc"
    packet = body + struct.pack("<I", zlib.crc32(body))
    link = SimulatedLink.symmetric(0.004, np.random.default_rng(0))
    link.inject("forward", packet, 0.0)
    assert link.remote.receive(0.001) == []
    assert link.forward.stats.decode_errors == 0
    assert link.remote.receive(0.001 * 2) == []
    assert link.remote.stats_in.decode_errors == 1


def test_per_second_and_summary_on_constant_rate() -> None:
    size = 100
    link = SimulatedLink.symmetric(0.04, np.random.default_rng(0))
    for k in range(3000):
        link.inject("forward", bytes(size), k * DT)
        link.forward.deliver(k * DT)
    link.forward.deliver(3.1)
    stats = link.forward.stats
    starts, packets, bits = stats.per_second(3.0)
    assert starts.tolist() == [0.0, 1.0, 2.0]
    assert packets.tolist() == [1000.0] * 3
    assert bits.tolist() == [8.0 * size * 1000] * 3
    summary = stats.summary(3.0)
    assert summary["packet_rate_hz"] == 1000
    assert summary["bitrate_bps"] == 8 * size * 1000
    assert summary["delivered_rate_hz"] == 1000
    assert summary["loss_rate"] == 0.0
    assert summary["mean_latency_s"] == pytest.approx(0.02)
    assert summary["p99_latency_s"] == pytest.approx(0.02)
    assert summary["sent_packets"] == 3000 and summary["decode_errors"] == 0
    short, _, _ = _run(ChannelConfig(), n=2500)
    _, half, _ = short.stats.per_second(2.5)
    assert half.tolist() == [1000.0, 1000.0, 1000.0]  # the last, half bin scaled to a rate
    assert math.isnan(ChannelStats().summary(1.0)["mean_latency_s"])


# -- validation ----------------------------------------------------------------------------

_BAD_CONFIGS: list[tuple[dict[str, Any], str]] = [
    ({"delay": -0.1}, r"delay .*\[0, inf\)"),
    ({"delay": math.nan}, r"delay .*\[0, inf\)"),
    ({"delay": math.inf}, r"delay .*\[0, inf\)"),
    ({"jitter": -0.001}, r"jitter .*\[0, inf\)"),
    ({"reorder_delay": -1.0}, r"reorder_delay .*\[0, inf\)"),
    ({"queue_limit_s": -1.0}, r"queue_limit_s .*\[0, inf\]"),
    ({"loss": 1.5}, r"loss .*\[0, 1\]"),
    ({"loss": -0.1}, r"loss .*\[0, 1\]"),
    ({"duplicate": 2.0}, r"duplicate .*\[0, 1\]"),
    ({"reorder": math.nan}, r"reorder .*\[0, 1\]"),
    ({"jitter_distribution": "cauchy"}, "normal, uniform, exponential, pareto"),
    ({"pareto_shape": 0.0}, r"pareto_shape .*> 0"),
    ({"bandwidth_bps": 0.0}, r"bandwidth_bps .*\(0, inf\]"),
    ({"fifo": 1}, "True or False"),
    ({"burst": 0.1}, "GilbertElliott or None"),
    ({"delay_profile": ((1.0, 0.1), (0.5, 0.2))}, "sorted by time"),
    ({"delay_profile": ((0.0, -0.1),)}, r"\[0, inf\)"),
    ({"delay_profile": ((0.0,),)}, r"\(float, float\) pairs"),
    ({"delay_profile": ((0.0, math.nan),)}, "finite"),
    ({"outages": ((2.0, 1.0),)}, "end > start"),
    ({"outages": ((1.0, 1.0),)}, "end > start"),
]


@pytest.mark.parametrize(("kwargs", "match"), _BAD_CONFIGS)
def test_bad_channel_config(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        ChannelConfig(**kwargs)


@pytest.mark.parametrize("field", ["p_good_to_bad", "p_bad_to_good", "loss_good", "loss_bad"])
@pytest.mark.parametrize("value", [-0.01, 1.01, math.nan])
def test_bad_gilbert_elliott(field: str, value: float) -> None:
    kwargs = {"p_good_to_bad": 0.1, "p_bad_to_good": 0.5, field: value}
    with pytest.raises(ConfigError, match=rf"{field} .*\[0, 1\]"):
        GilbertElliott(**kwargs)


def test_config_normalises_sequences() -> None:
    cfg = ChannelConfig(delay_profile=[[0, 0.1], [1, 0.2]], outages=[[1, math.inf]])  # type: ignore[arg-type]
    assert cfg.delay_profile == ((0.0, 0.1), (1.0, 0.2))
    assert cfg.outages == ((1.0, math.inf),)
    hash(cfg)


def test_bad_link_use() -> None:
    rng = np.random.default_rng(0)
    with pytest.raises(ConfigError, match="valid: "):
        SimulatedLink.symmetric(0.1, rng, lossy=0.1)
    with pytest.raises(ConfigError, match="valid: "):
        SimulatedLink.symmetric(0.1, rng, delay=0.1)
    with pytest.raises(ConfigError, match=r"\[0, inf\)"):
        SimulatedLink.symmetric(-0.1, rng)
    with pytest.raises(ConfigError, match="ChannelConfig"):
        SimulatedLink(ChannelConfig(), "fast", rng)  # type: ignore[arg-type]
    link = SimulatedLink.symmetric(0.1, rng, loss=0.1)
    assert link.forward.config == link.backward.config == ChannelConfig(delay=0.05, loss=0.1)
    with pytest.raises(ConfigError, match="forward, backward"):
        link.inject("sideways", b"x", 0.0)
    link.forward.send(b"x", 1.0)
    with pytest.raises(LinkError, match="must not decrease"):
        link.forward.send(b"x", 0.5)
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ConfigError, match="> 0"):
            link.forward.stats.summary(bad)
        with pytest.raises(ConfigError, match="> 0"):
            link.forward.stats.per_second(bad)

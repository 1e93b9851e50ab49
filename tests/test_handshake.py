"""Tests of the session handshake (lagless.link.handshake) and the clock estimation
(lagless.link.clocksync): over a simulated link with delay, jitter and loss, mismatches and
timeouts, and fuzzing of the decoders and of the state machine. Time is simulated only."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from lagless.config import as_dict, group, param
from lagless.errors import ConfigError, DecodeError, LinkError
from lagless.link import ChannelConfig, SimulatedLink
from lagless.link.clocksync import ClockEstimator, ClockSample, one_way_delay
from lagless.link.handshake import (
    Capabilities,
    CapabilityRange,
    Handshake,
    HandshakeError,
    HandshakeResult,
    Hello,
    Ping,
    Pong,
    Refusal,
    RefusalReason,
    Welcome,
    config_digest,
    config_json,
    decode_handshake,
    is_handshake_message,
)
from lagless.link.handshake_messages import MAX_CONFIG_JSON, MAX_TEXT, one_line
from lagless.messages import HEADER_SIZE, OVERHEAD, PROTOCOL_VERSION, Message, RobotState, decode, encode
from lagless.operators.device import device_preset

DT = 0.001  # the driver's tick [s]


@dataclass(frozen=True)
class _Operator:
    stiffness: float = param(300.0, "N/m", "operator arm stiffness", low=0.0)
    damping: float = param(8.0, "N·s/m", "operator arm damping", low=0.0)


@dataclass(frozen=True)
class _Config:
    delay: float = param(0.5, "s", "round-trip delay", low=0.0)
    robot_stiffness: float = param(1500.0, "N/m", "robot impedance stiffness", low=0.0)
    device: str = param("omega6", "", "haptic device", choices=("omni", "omega6"))
    operator: _Operator = group(_Operator)


CONFIG = _Config()
OMEGA = device_preset("omega6").capabilities()
OMNI = device_preset("omni").capabilities()


def _nonce(i: int) -> bytes:
    return hashlib.sha256(b"nonce %d" % i).digest()[:16]


def _make(role: str, **kw: Any) -> Handshake:
    args: dict[str, Any] = {
        "scenario": "direct",
        "config": CONFIG,
        "capabilities": OMEGA,
        "nonce": _nonce(0 if role == "local" else 1),
        "timeout": 5.0,
        "retry_interval": 0.2,
        "ping_interval": 0.02,
    }
    args.update(kw)
    scenario = args.pop("scenario")
    config = args.pop("config")
    caps = args.pop("capabilities")
    return Handshake(role, scenario, config, caps, **args)


def _with_version(data: bytes, version: int) -> bytes:
    """A packet's bytes with another header version (and its CRC redone)."""
    head = bytearray(data[:-4])
    head[2] = version
    return bytes(head) + struct.pack("<I", zlib.crc32(bytes(head)))


@dataclass
class Run:
    local: HandshakeResult
    remote: HandshakeResult
    sent: dict[str, list[Message]]
    link: SimulatedLink
    end: float  # [s], true time


def _drive(
    link: SimulatedLink,
    local: Handshake,
    remote: Handshake,
    *,
    offsets: tuple[float, float] = (0.0, 0.0),
    duration: float = 30.0,
    drop: Callable[[str, Message], bool] | None = None,
    versions: tuple[int, int] | None = None,
) -> Run:
    """Run both handshakes on 1 ms ticks of true time until both end. Each side reads its own
    clock, true time + its offset [s]. With ``versions``, packets go on the raw channels with
    those header versions and are read with decode_handshake; otherwise through the endpoints."""
    sides = (
        ("local", local, link.local, link.forward, link.backward, offsets[0]),
        ("remote", remote, link.remote, link.backward, link.forward, offsets[1]),
    )
    sent: dict[str, list[Message]] = {"local": [], "remote": []}
    seq = {"local": 0, "remote": 0}
    t = 0.0
    for k in range(int(duration / DT) + 1):
        t = k * DT
        for _name, hs, endpoint, _, inbound, offset in sides:
            if versions is None:
                messages = [p.message for p in endpoint.receive(t)]
            else:
                messages = []
                for data in inbound.deliver(t):
                    try:
                        messages.append(decode_handshake(data).message)
                    except DecodeError:
                        pass
            for message in messages:
                assert hs.on_message(message, t + offset)
        for name, hs, endpoint, out, _, offset in sides:
            for message in hs.step(t + offset):
                sent[name].append(message)
                if drop is not None and drop(name, message):
                    continue
                if versions is None:
                    endpoint.send(message, t)
                else:
                    version = versions[0 if name == "local" else 1]
                    out.send(_with_version(encode(message, seq[name], t), version), t)
                    seq[name] += 1
        if local.done and remote.done:
            break
    assert local.result is not None and remote.result is not None, "the driver ran out of time"
    return Run(local.result, remote.result, sent, link, t)


def _link(seed: int = 0, delay: float = 0.5, **impairments: Any) -> SimulatedLink:
    return SimulatedLink.symmetric(delay, np.random.default_rng(seed), **impairments)


def _count(messages: list[Message], kind: type) -> int:
    return sum(isinstance(m, kind) for m in messages)


# -- completing -----------------------------------------------------------------------------


def test_handshake_over_a_delayed_jittery_lossy_link_completes_and_agrees() -> None:
    local, remote = _make("local"), _make("remote")
    theta_local, theta_remote = 12.5, 1.7e9  # each side's clock − true time [s]
    run = _drive(_link(3, 0.5, jitter=0.005, loss=0.2), local, remote, offsets=(theta_local, theta_remote))
    a, b = run.local, run.remote
    assert a.ok and b.ok, (a.error, b.error)
    assert a.error == b.error == "" and a.reason is None and a.refusal is None
    assert a.peer == remote.hello and b.peer == local.hello
    assert a.session_nonces == b.session_nonces == (local.nonce, remote.nonce)
    assert a.samples >= local.pings and b.samples >= remote.pings
    tol = 6 * 0.005 / math.sqrt(2) + DT / 2 + 1e-6  # see test_clock_offset_matches_the_injected_offset
    assert abs(a.clock_offset - (theta_remote - theta_local)) <= tol
    assert abs(b.clock_offset - (theta_local - theta_remote)) <= tol
    assert abs(a.clock_offset + b.clock_offset) <= 2 * tol
    for r in (a, b):
        assert r.check() is r
        assert 0.0 <= r.round_trip <= 0.5 + 12 * 0.005 + 2 * DT


def test_handshake_is_deterministic_by_seed() -> None:
    def once() -> tuple[Any, ...]:
        run = _drive(_link(7, 0.3, jitter=0.004, loss=0.3), _make("local"), _make("remote"))
        return run.local, run.remote, run.end

    assert once() == once()


def test_each_side_also_works_through_a_real_scenario_config() -> None:
    from lagless.scenarios import get_scenario

    config = get_scenario("direct").default_config()
    local = _make("local", config=config)
    remote = _make("remote", config=config)
    run = _drive(_link(1, 0.1), local, remote)
    assert run.local.ok and run.remote.ok
    assert run.local.peer is not None and run.local.peer.config_values() == json.loads(config_json(config))
    assert local.config_digest == config_digest(config) == config_digest(as_dict(config))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    delay=st.floats(0.0, 1.0),
    jitter=st.floats(0.0, 0.01),
    loss=st.floats(0.0, 0.3),
    theta_local=st.one_of(st.floats(-1e6, 1e6), st.just(0.0)),
    theta_remote=st.one_of(st.floats(-1e6, 1e6), st.floats(1.5e9, 1.8e9)),
    estimator=st.sampled_from(["min_delay", "median"]),
)
def test_clock_offset_matches_the_injected_offset(
    seed: int,
    delay: float,
    jitter: float,
    loss: float,
    theta_local: float,
    theta_remote: float,
    estimator: str,
) -> None:
    # Tolerance: an exchange's offset error is (d_f − d_b) / 2. With the same base delay both
    # ways and normal jitter of std σ per direction (clipping a delay at 0 only shrinks the
    # difference), |d_f − d_b| / 2 <= |j_f − j_b| / 2, which is normal with std σ/√2; 6 of
    # those bound every one of the ~50 exchanges but with probability ~1e-7. Receiving on
    # 1 ms ticks adds (q_f − q_b) / 2 with q in [0, 1 ms). The chosen sample (least delay) and
    # the median both lie within the bound of the samples, and floats at 1.7e9 s add ~1e-7.
    local, remote = _make("local", estimator=estimator), _make("remote", estimator=estimator)
    link = _link(seed, delay, jitter=jitter, loss=loss)
    run = _drive(link, local, remote, offsets=(theta_local, theta_remote))
    assert run.local.ok and run.remote.ok, (run.local.error, run.remote.error)
    tol = 6 * jitter / math.sqrt(2) + DT / 2 + 1e-6
    assert abs(run.local.clock_offset - (theta_remote - theta_local)) <= tol
    assert abs(run.remote.clock_offset - (theta_local - theta_remote)) <= tol


def test_asymmetric_delay_biases_the_offset_by_half_the_asymmetry() -> None:
    forward, backward = ChannelConfig(delay=0.3), ChannelConfig(delay=0.1)
    link = SimulatedLink(forward, backward, np.random.default_rng(0))
    run = _drive(link, _make("local"), _make("remote"), offsets=(0.0, 100.0))
    bias = (0.3 - 0.1) / 2  # local → remote is the slower way: the remote clock seems ahead
    assert abs(run.local.clock_offset - (100.0 + bias)) <= DT / 2 + 1e-9
    assert abs(run.remote.clock_offset - (-100.0 - bias)) <= DT / 2 + 1e-9
    assert abs(run.local.round_trip - 0.4) <= DT + 1e-9


def test_one_way_delay_measured_across_clocks() -> None:
    theta_local, theta_remote = -3.0, 5000.0
    link = _link(5, 0.4, jitter=0.002)
    local, remote = _make("local"), _make("remote")
    run = _drive(link, local, remote, offsets=(theta_local, theta_remote))
    result = run.local
    assert result.ok
    # The remote stamps packets with its own clock; the local side reads them on its own.
    start = run.end + DT
    for k in range(50):
        t = start + 0.01 * k
        link.backward.send(encode(RobotState((0, 0, 0), (0, 0, 0), (0, 0, 0)), k, t + theta_remote), t)
    delivered = link.backward.deliver_timed(1e9)
    tol = 6 * 0.002 / math.sqrt(2) + DT / 2 + 1e-6
    latencies = link.backward.stats.latencies[-len(delivered) :]
    for (arrival, data), latency in zip(delivered, latencies, strict=True):
        packet = decode(data)
        if not isinstance(packet.message, RobotState):
            continue
        measured = result.one_way_delay(packet.send_time, arrival + theta_local)
        assert abs(measured - latency) <= tol
        assert measured == one_way_delay(packet.send_time, arrival + theta_local, result.clock_offset)


def test_hello_is_retransmitted_over_a_lossy_link() -> None:
    run = _drive(_link(11, 0.2, loss=0.5), _make("local"), _make("remote"))
    assert run.local.ok and run.remote.ok
    assert _count(run.sent["local"], Hello) >= 2 and _count(run.sent["remote"], Hello) >= 2
    assert run.link.forward.stats.lost_random > 0 and run.link.backward.stats.lost_random > 0


def test_hello_is_retransmitted_through_an_outage() -> None:
    link = SimulatedLink(
        ChannelConfig(delay=0.05, outages=((0.0, 2.0),)), ChannelConfig(delay=0.05), np.random.default_rng(0)
    )
    local, remote = _make("local"), _make("remote")
    run = _drive(link, local, remote)
    assert run.local.ok and run.remote.ok
    assert link.forward.stats.lost_outage >= 2.0 / local.retry_interval - 1
    assert run.end > 2.0


def test_a_restarted_peer_is_taken_over() -> None:
    local = _make("local")
    first, second = _make("remote", nonce=_nonce(5)), _make("remote", nonce=_nonce(6))
    assert local.on_message(first.hello, 0.0)
    local.step(0.0)
    assert local.on_message(Welcome(local.nonce, first.nonce), 0.1)
    assert local.phase == "sync"
    local.on_message(second.hello, 0.2)  # the peer restarted with a fresh nonce
    assert local.phase == "hello"
    out = local.step(0.2)
    assert Welcome(second.nonce, local.nonce) in out
    run = _drive(_link(0, 0.1), local, second, offsets=(0.3, 0.0))
    assert run.local.ok and run.local.peer == second.hello


def test_a_finished_handshake_keeps_answering() -> None:
    run_local, run_remote = _make("local"), _make("remote")
    run = _drive(_link(2, 0.1), run_local, run_remote)
    assert run.local.ok
    now = run.end + 1.0
    assert run_local.on_message(run_remote.hello, now)
    assert run_local.on_message(Ping(77, 3.0, True), now)
    out = run_local.step(now)
    assert Welcome(run_remote.nonce, run_local.nonce) in out
    assert Pong(77, 3.0, now, now, True) in out
    assert run_local.result == run.local  # unchanged


# -- mismatches -----------------------------------------------------------------------------


_MISMATCHES: dict[str, tuple[dict[str, Any], dict[str, Any], RefusalReason, str]] = {
    "version": (
        {},
        {"protocol_version": PROTOCOL_VERSION + 1},
        RefusalReason.VERSION,
        f"protocol version mismatch: local speaks {PROTOCOL_VERSION}, remote speaks {PROTOCOL_VERSION + 1}",
    ),
    "role": (
        {},
        {"role": "local"},
        RefusalReason.ROLE,
        "role mismatch: both sides are 'local'; one must be 'local', the other 'remote'",
    ),
    "scenario": (
        {},
        {"scenario": "xu_exploration"},
        RefusalReason.SCENARIO,
        "scenario mismatch: local runs 'direct', remote runs 'xu_exploration'",
    ),
    "config": (
        {},
        {"config": dataclasses.replace(CONFIG, robot_stiffness=900.0, operator=_Operator(stiffness=1.0))},
        RefusalReason.CONFIG,
        "config mismatch in 2 parameter(s): operator.stiffness, robot_stiffness",
    ),
    "config_digest_only": (
        {"send_config": False},
        {"send_config": False, "config": dataclasses.replace(CONFIG, delay=1.0)},
        RefusalReason.CONFIG,
        f"config mismatch: digests differ (local has {config_digest(CONFIG)[:4].hex()}, remote has "
        f"{config_digest(dataclasses.replace(CONFIG, delay=1.0))[:4].hex()}); the parameters were not sent",
    ),
    "capabilities": (
        {"capabilities": OMNI},
        {"requires": CapabilityRange(min_force=10.0)},
        RefusalReason.CAPABILITIES,
        "capabilities out of range: remote requires of the local device max_force >= 10 N, has 3.3 N",
    ),
    "capabilities_of_the_remote": (
        {"requires": CapabilityRange(min_dof=6)},
        {},
        RefusalReason.CAPABILITIES,
        "capabilities out of range: local requires of the remote device at least 6 DoF, has 3",
    ),
}


@pytest.mark.parametrize("case", sorted(_MISMATCHES))
@pytest.mark.parametrize("loss", [0.0, 0.4])
def test_mismatch_is_refused_on_both_sides_with_one_line(case: str, loss: float) -> None:
    local_kw, remote_kw, reason, line = _MISMATCHES[case]
    remote_kw = {"nonce": _nonce(1), **remote_kw}
    role = remote_kw.pop("role", "remote")
    local, remote = _make("local", **local_kw), _make(role, **remote_kw)
    run = _drive(_link(4, 0.3, loss=loss, jitter=0.003), local, remote)
    for result in (run.local, run.remote):
        assert not result.ok
        assert result.reason == reason
        assert result.refusal is not None and result.refusal.reason == reason
        assert result.session_nonces is None and math.isnan(result.clock_offset)
        assert "\n" not in result.error
        with pytest.raises(HandshakeError, match=r"mismatch|out of range") as info:
            result.check()
        assert isinstance(info.value, LinkError) and info.value.reason == reason
        with pytest.raises(LinkError, match="handshake failed"):
            result.one_way_delay(0.0, 1.0)
    if case == "role":
        assert run.local.error == run.remote.error == line
    else:
        assert run.local.error == line and run.remote.error == line
    assert _count(run.sent["local"] + run.sent["remote"], Refusal) >= 1
    assert _count(run.sent["local"] + run.sent["remote"], Ping) == 0


def test_version_mismatch_across_header_versions() -> None:
    # A peer of another version: its packet headers carry its version, so plain decode drops
    # them; decode_handshake reads its Hello and Refusal (frozen layouts), and both sides name it.
    other = PROTOCOL_VERSION + 1
    local, remote = _make("local"), _make("remote", protocol_version=other)
    run = _drive(_link(0, 0.2, loss=0.2), local, remote, versions=(PROTOCOL_VERSION, other))
    line = f"protocol version mismatch: local speaks {PROTOCOL_VERSION}, remote speaks {other}"
    assert run.local.reason == run.remote.reason == RefusalReason.VERSION
    assert run.local.error == run.remote.error == line
    data = _with_version(encode(remote.hello, 0, 0.0), other)
    with pytest.raises(DecodeError, match="version"):
        decode(data)
    assert decode_handshake(data).message == remote.hello
    with pytest.raises(DecodeError, match="version"):
        decode_handshake(_with_version(encode(Ping(1, 0.0), 0, 0.0), other))
    with pytest.raises(DecodeError, match="CRC"):
        decode_handshake(data[:-1] + bytes([data[-1] ^ 1]))


# -- timeouts -------------------------------------------------------------------------------


def test_timeout_without_a_peer() -> None:
    hs = _make("local", timeout=2.0)
    link = _link(0, 0.2)
    t = 0.0
    while not hs.done:
        for message in hs.step(t):
            link.local.send(message, t)
        t += DT
    result = hs.result
    assert result is not None and not result.ok and result.reason == RefusalReason.TIMEOUT
    assert result.error.startswith("handshake timed out after 2 s as 'local': no answer from the peer to ")
    assert link.forward.stats.sent_packets == 10  # one Hello every 0.2 s
    with pytest.raises(HandshakeError, match="timed out") as info:
        result.check()
    assert info.value.reason == RefusalReason.TIMEOUT


def test_timeout_when_one_direction_is_down() -> None:
    down = ChannelConfig(delay=0.1, outages=((0.0, math.inf),))
    link = SimulatedLink(ChannelConfig(delay=0.1), down, np.random.default_rng(0))
    run = _drive(link, _make("local", timeout=2.0), _make("remote", timeout=2.0))
    assert run.local.reason == run.remote.reason == RefusalReason.TIMEOUT
    assert "no answer from the peer" in run.local.error
    assert "the peer's Hello arrived but the peer never welcomed this side's" in run.remote.error
    assert run.remote.peer is not None


def test_timeout_in_the_clock_phase_names_the_samples() -> None:
    run = _drive(
        _link(0, 0.1),
        _make("local", timeout=2.0),
        _make("remote", timeout=2.0),
        drop=lambda side, m: isinstance(m, Pong) and side == "remote",
    )
    assert run.local.reason == RefusalReason.TIMEOUT
    assert run.local.error.endswith("0 of 8 clock samples taken")
    assert run.remote.error.endswith("the peer never finished its clock samples")


# -- clock estimation -----------------------------------------------------------------------


def test_clock_sample_arithmetic() -> None:
    # offset 10 s, forward delay 0.1 s, hold 0.1 s, backward delay 0.3 s
    s = ClockSample(0.0, 10.1, 10.2, 0.5)
    assert s.offset == pytest.approx(10.0 + (0.1 - 0.3) / 2)
    assert s.delay == pytest.approx(0.4)
    assert s.valid
    assert not ClockSample(0.0, 10.2, 10.1, 0.5).valid  # sent before received
    assert not ClockSample(0.0, 10.1, 10.2, -0.1).valid
    assert not ClockSample(0.0, 10.1, 10.2, math.nan).valid
    assert not ClockSample(0.0, 0.0, 0.5, 0.2).valid  # negative delay


def test_clock_estimators() -> None:
    samples = [ClockSample(0.0, 5.0 + d, 5.0 + d, 2 * d) for d in (0.3, 0.1, 0.2)]
    samples.append(ClockSample(0.0, 5.5, 5.5, 0.6))  # offset 5.2, delay 0.6
    low = ClockEstimator("min_delay")
    mid = ClockEstimator("median")
    assert low.estimate() is None
    for s in samples:
        assert low.add(s) and mid.add(s)
    assert not low.add(ClockSample(1.0, 0.0, 0.0, 0.0))
    assert low.estimate() == pytest.approx((5.0, 0.2, 4))
    e = mid.estimate()
    assert e is not None and e.offset == pytest.approx(5.0) and e.round_trip == pytest.approx(0.5)
    assert e.one_way_delay(105.0, 100.5) == pytest.approx(0.5)
    low.clear()
    assert len(low) == 0
    with pytest.raises(ConfigError, match="min_delay, median"):
        ClockEstimator("mean")


# -- config, capabilities, validation -------------------------------------------------------


def test_config_digest_is_canonical() -> None:
    a = {"b": 1.0, "a": {"y": 2, "x": [1, 2]}}
    b = {"a": {"x": [1, 2], "y": 2}, "b": 1.0}
    assert config_json(a) == config_json(b) == '{"a":{"x":[1,2],"y":2},"b":1.0}'
    assert config_digest(a) == config_digest(b) == hashlib.sha256(config_json(a).encode()).digest()
    assert config_digest(CONFIG) == config_digest(as_dict(CONFIG))
    assert config_digest(CONFIG) != config_digest(dataclasses.replace(CONFIG, delay=0.6))
    with pytest.raises(ConfigError, match="canonical JSON"):
        config_json({"x": math.nan})
    with pytest.raises(ConfigError, match="dataclass or a mapping"):
        config_json(3)


def test_capabilities_and_ranges_validate() -> None:
    for bad in (
        dict(dof=0),
        dict(dof=True),
        dict(workspace=(0.1, 0.0, 0.1)),
        dict(workspace=(0.1, 0.1)),
        dict(max_force=math.inf),
        dict(max_stiffness=-1.0),
    ):
        with pytest.raises(ConfigError, match="capabilities"):
            dataclasses.replace(OMEGA, **bad)
    for bad in (
        dict(min_dof=0),
        dict(min_dof=4, max_dof=3),
        dict(min_force=-1.0),
        dict(min_force=5.0, max_force=4.0),
        dict(min_stiffness=math.nan),
        dict(min_workspace=(0.1, math.inf, 0.0)),
    ):
        with pytest.raises(ConfigError):
            CapabilityRange(**bad)
    wide = CapabilityRange(min_workspace=(0.1, 0.0, 0.0))
    assert wide.violation(OMEGA) == "a workspace half-extent of at least 0.1 m along x, has 0.08 m"
    assert (
        CapabilityRange(max_stiffness=2000.0).violation(OMEGA) == "max_stiffness <= 2000 N/m, has 14500 N/m"
    )
    assert CapabilityRange(max_dof=2).violation(OMEGA) == "at most 2 DoF, has 3"
    assert CapabilityRange().violation(OMNI) is None


def test_handshake_arguments_validate() -> None:
    with pytest.raises(ConfigError, match="local, remote"):
        _make("master")
    for kw, match in (
        ({"timeout": 0.0}, "timeout"),
        ({"retry_interval": math.nan}, "retry_interval"),
        ({"ping_interval": -1.0}, "ping_interval"),
        ({"pings": 0}, "pings"),
        ({"nonce": b"short"}, "nonce"),
        ({"protocol_version": 256}, "protocol_version"),
        ({"scenario": "two\nlines"}, "scenario"),
        ({"estimator": "mean"}, "min_delay"),
        ({"capabilities": (3, (1, 1, 1), 1.0, 1.0)}, "Capabilities"),
        ({"requires": {"min_dof": 3}}, "CapabilityRange"),
    ):
        with pytest.raises(ConfigError, match=match):
            _make("local", **kw)
    assert len(Handshake("local", "s", {}, OMEGA).nonce) == 16
    assert Handshake("local", "s", {}, OMEGA).nonce != Handshake("local", "s", {}, OMEGA).nonce


def test_time_must_be_finite_and_must_not_decrease() -> None:
    hs = _make("local")
    hs.step(1.0)
    with pytest.raises(LinkError, match="must not decrease"):
        hs.step(0.5)
    with pytest.raises(LinkError, match="finite"):
        hs.on_message(Ping(0, 0.0), math.inf)


def test_other_messages_are_not_taken() -> None:
    hs = _make("local")
    state = RobotState((0, 0, 0), (0, 0, 0), (0, 0, 0))
    assert not is_handshake_message(state) and not hs.on_message(state, 0.0)
    assert all(is_handshake_message(m) for m in (hs.hello, Ping(0, 0.0), Pong(0, 0, 0, 0)))


def test_one_line_escapes_and_cuts() -> None:
    assert one_line("a\nb\x1b") == "a\\nb\\x1b"
    long = one_line("é" * 5000)
    assert len(long.encode()) <= MAX_TEXT and long.endswith("…") and long.isprintable()


# -- decoders -------------------------------------------------------------------------------

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
positive = st.floats(min_value=1e-9, max_value=1e12, allow_nan=False)
nonce = st.binary(min_size=16, max_size=16)
capabilities = st.builds(
    Capabilities, st.integers(1, 255), st.tuples(positive, positive, positive), positive, positive
)
json_values = st.recursive(
    st.one_of(st.booleans(), st.integers(-(2**53), 2**53), finite, st.text(max_size=10)),
    lambda inner: st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12,
)
configs = st.dictionaries(st.text(max_size=12), json_values, max_size=8)
printable = st.text(max_size=40).filter(str.isprintable)


@st.composite
def hellos(draw: st.DrawFn) -> Hello:
    config = draw(configs)
    text = config_json(config)
    sent = draw(st.booleans())
    digest = (
        hashlib.sha256(text.encode()).digest()
        if sent or draw(st.booleans())
        else draw(st.binary(min_size=32, max_size=32))
    )
    return Hello(
        draw(st.integers(0, 255)),
        draw(st.sampled_from(["local", "remote"])),
        draw(printable),
        digest,
        draw(nonce),
        draw(capabilities),
        text if sent else "",
    )


reasons = st.sampled_from([r for r in RefusalReason if r is not RefusalReason.TIMEOUT])
handshake_messages = st.one_of(
    hellos(),
    st.builds(Welcome, nonce, nonce),
    st.builds(Refusal, reasons, nonce, printable),
    st.builds(Ping, st.integers(0, 2**32 - 1), finite, st.booleans()),
    st.builds(Pong, st.integers(0, 2**32 - 1), finite, finite, finite, st.booleans()),
)
_CLASSES = (Hello, Welcome, Refusal, Ping, Pong)


@given(handshake_messages, st.integers(0, 2**32 - 1), finite)
def test_messages_round_trip(message: Message, seq: int, send_time: float) -> None:
    data = encode(message, seq, send_time)
    for read in (decode, decode_handshake):
        packet = read(data)
        assert packet.message == message and packet.seq == seq and packet.send_time == send_time
        assert packet.size == len(data)


@given(st.sampled_from(_CLASSES), st.binary(max_size=300))
def test_random_payloads_raise_only_decode_error(cls: Any, payload: bytes) -> None:
    try:
        message = cls.from_payload(payload)
    except DecodeError:
        return
    assert cls.from_payload(message.payload()) == message


@given(st.integers(0, 255), st.sampled_from(_CLASSES), st.binary(max_size=300))
def test_random_packets_of_any_version_raise_only_decode_error(
    version: int, cls: Any, payload: bytes
) -> None:
    head = struct.pack("<2sBBIdI", b"LL", version, cls.TYPE_ID, 0, 0.0, len(payload)) + payload
    data = head + struct.pack("<I", zlib.crc32(head))
    try:
        decode_handshake(data)
    except DecodeError:
        pass


@given(st.binary(max_size=200))
def test_random_bytes_raise_only_decode_error(data: bytes) -> None:
    with pytest.raises(DecodeError):
        decode_handshake(data)


@given(handshake_messages, st.data())
def test_corrupted_payloads_raise_only_decode_error(message: Message, data: st.DataObject) -> None:
    payload = bytearray(message.payload())
    cut = data.draw(st.integers(0, len(payload)))
    edits = data.draw(
        st.lists(st.tuples(st.integers(0, max(len(payload) - 1, 0)), st.integers(0, 255)), max_size=4)
    )
    for at, value in edits:
        if at < len(payload):
            payload[at] = value
    mutated = bytes(payload[: cut if data.draw(st.booleans()) else len(payload)])
    try:
        type(message).from_payload(mutated)  # type: ignore[attr-defined]
    except DecodeError:
        pass


def _hello_payload(blob: bytes, digest: bytes) -> bytes:
    head = OMEGA
    fixed = struct.pack("<BB16s32sB3dddB", 1, 0, bytes(16), digest, head.dof, *head.workspace, 1.0, 1.0, 1)
    return fixed + b"s" + struct.pack("<I", len(blob)) + blob


def test_hello_decoder_refuses_bad_configs() -> None:
    bomb = zlib.compress(b" " * (MAX_CONFIG_JSON + 10))
    with pytest.raises(DecodeError, match="inflates"):
        Hello.from_payload(_hello_payload(bomb, bytes(32)))
    text = b'{"a":1}'
    with pytest.raises(DecodeError, match="digest"):
        Hello.from_payload(_hello_payload(zlib.compress(text), bytes(32)))
    for raw in (b"[1,2]", b'{"a":NaN}', b"{" * 100_000, b"\xff"):
        with pytest.raises(DecodeError):
            Hello.from_payload(_hello_payload(zlib.compress(raw), hashlib.sha256(raw).digest()))
    with pytest.raises(DecodeError, match="truncated"):
        Hello.from_payload(_hello_payload(zlib.compress(text)[:-2], hashlib.sha256(text).digest()))
    good = Hello.from_payload(_hello_payload(zlib.compress(text), hashlib.sha256(text).digest()))
    assert good.config_values() == {"a": 1}


def test_decoders_refuse_bad_numbers_and_text() -> None:
    hello = bytearray(_make("local").hello.payload())
    struct.pack_into("<d", hello, 75, -1.0)  # max force
    with pytest.raises(DecodeError, match="max_force"):
        Hello.from_payload(bytes(hello))
    struct.pack_into("<d", hello, 75, math.nan)
    with pytest.raises(DecodeError):
        Hello.from_payload(bytes(hello))
    with pytest.raises(DecodeError, match="not finite"):
        Ping.from_payload(struct.pack("<Id?", 0, math.inf, False))
    with pytest.raises(DecodeError, match="non-finite"):
        Pong.from_payload(struct.pack("<I3d?", 0, 0.0, math.nan, 0.0, False))
    two_lines = b"a\nb"
    with pytest.raises(DecodeError, match="one printable line"):
        Refusal.from_payload(struct.pack("<B16sH", 1, bytes(16), len(two_lines)) + two_lines)
    with pytest.raises(DecodeError, match="reason code 6"):
        Refusal.from_payload(struct.pack("<B16sH", 6, bytes(16), 0))
    with pytest.raises(ValueError, match="one printable line"):
        Refusal(RefusalReason.SCENARIO, bytes(16), "a\nb").payload()
    with pytest.raises(ValueError, match="reason"):
        Refusal(RefusalReason.TIMEOUT, bytes(16), "late").payload()
    with pytest.raises(ValueError, match="digest"):
        dataclasses.replace(_make("local").hello, config_json='{"x":1}').payload()
    assert len(encode(_make("local").hello, 0, 0.0)) - OVERHEAD == len(_make("local").hello.payload())
    assert HEADER_SIZE == 20


# -- state machine fuzzing ------------------------------------------------------------------

_PEER = _make("remote")


_CHANGES = ("none", "none", "protocol", "role", "scenario", "config", "caps", "nonce")


def _variants(data: st.DataObject, base: Hello, changes: tuple[str, ...]) -> Hello:
    """The good peer's Hello, or one with a field changed (which may or may not match)."""
    draw = data.draw
    change = draw(st.sampled_from(changes))
    if change == "protocol":
        return dataclasses.replace(base, protocol=draw(st.integers(0, 255)))
    if change == "role":
        return dataclasses.replace(base, role=draw(st.sampled_from(["local", "remote"])))
    if change == "scenario":
        return dataclasses.replace(base, scenario=draw(st.sampled_from(["direct", "xu_wave", ""])))
    if change == "config":
        text = config_json(dataclasses.replace(CONFIG, delay=draw(st.sampled_from([0.5, 0.7]))))
        return dataclasses.replace(
            base, config_digest=hashlib.sha256(text.encode()).digest(), config_json=text
        )
    if change == "caps":
        return dataclasses.replace(base, capabilities=draw(st.sampled_from([OMEGA, OMNI])))
    if change == "nonce":
        return dataclasses.replace(base, nonce=draw(st.sampled_from([_nonce(1), _nonce(2), _nonce(0)])))
    return base


# What the adversary does next; weighted so that a fair share of runs get through to "ok".
_KINDS = (
    "step",
    "hello",
    "hello",
    "welcome",
    "welcome",
    "refusal",
    "ping",
    "ping",
    "pong",
    "echo",
    "echo",
    "echo",
)


@settings(max_examples=300, deadline=None)
@given(st.data())
def test_state_machine_never_crashes_nor_accepts_a_mismatch(data: st.DataObject) -> None:
    hs = _make("local", timeout=3.0, pings=2, requires=CapabilityRange(min_force=5.0))
    now = 0.0
    sent: list[Message] = []
    changes = data.draw(st.sampled_from([("none",), _CHANGES]))  # a friendly or a hostile peer
    for _ in range(data.draw(st.integers(1, 60))):
        kind = data.draw(st.sampled_from(_KINDS))
        message: Message | None = None
        if kind == "hello":
            message = _variants(data, _PEER.hello, changes)
        elif kind == "welcome":
            echo = data.draw(st.sampled_from([hs.nonce, _nonce(9)]))
            message = Welcome(echo, data.draw(st.sampled_from([_nonce(1), _nonce(2)])))
        elif kind == "refusal":
            echo = data.draw(st.sampled_from([hs.nonce, _nonce(9), _nonce(9)]))
            message = Refusal(data.draw(reasons), echo, "no")
        elif kind == "ping":
            message = Ping(data.draw(st.integers(0, 5)), data.draw(finite), data.draw(st.booleans()))
        elif kind == "pong":
            message = data.draw(st.builds(Pong, st.integers(0, 5), finite, finite, finite, st.booleans()))
        elif kind == "echo":
            pings = [m for m in sent if isinstance(m, Ping)]
            if pings:
                ping = data.draw(st.sampled_from(pings))
                t1 = data.draw(st.floats(-1e3, 1e3))
                message = Pong(
                    ping.id, ping.t0, t1, t1 + data.draw(st.floats(0, 0.1)), data.draw(st.booleans())
                )
        now += data.draw(st.sampled_from([0.0, 0.001, 0.05, 0.3]))
        if message is not None:
            judged = hs.mismatch(message) if isinstance(message, Hello) else None
            live = isinstance(message, Hello) and message.nonce != hs.nonce and message != hs.peer
            live = live and hs.phase != "done"
            assert hs.on_message(message, now)
            if live and judged is not None and isinstance(message, Hello):
                out = hs.step(now)
                sent.extend(out)
                assert hs.result is not None and not hs.result.ok and hs.result.reason == judged.reason
                assert Refusal(judged.reason, message.nonce, judged.text) in out
        if kind == "step" or data.draw(st.booleans()):
            out = hs.step(now)
            sent.extend(out)
            for m in out:
                decode(encode(m, 0, now))  # everything it sends is well-formed
    result = hs.result
    event("open" if result is None else "ok" if result.ok else str(result.reason))
    if result is not None and result.ok:
        peer = result.peer
        assert peer is not None and hs.mismatch(peer) is None
        assert peer.role == "remote" and peer.protocol == PROTOCOL_VERSION and peer.scenario == "direct"
        assert peer.config_digest == hs.config_digest and peer.capabilities.max_force >= 5.0
        assert result.session_nonces == (hs.nonce, peer.nonce)
        assert math.isfinite(result.clock_offset) and result.round_trip >= 0


@settings(max_examples=40, deadline=None)
@given(st.data())
def test_shuffled_duplicated_dropped_real_traffic_never_crashes(data: st.DataObject) -> None:
    # Record a real exchange, then replay the remote's messages to a fresh local side in any order.
    local, remote = _make("local"), _make("remote")
    run = _drive(_link(0, 0.1), local, remote)
    traffic = run.sent["remote"]
    replay = data.draw(st.lists(st.sampled_from(traffic), max_size=len(traffic) * 2))
    fresh = _make("local", timeout=1.0)
    now = 0.0
    fresh.step(now)
    for message in replay:
        now += data.draw(st.sampled_from([0.0, 0.01, 0.2]))
        fresh.on_message(message, now)
        for m in fresh.step(now):
            decode(encode(m, 0, now))
    fresh.step(now + 2.0)
    result = fresh.result
    assert result is not None
    event("ok" if result.ok else str(result.reason))
    if result.ok:
        assert result.peer == remote.hello
    else:
        assert result.reason == RefusalReason.TIMEOUT

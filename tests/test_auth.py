"""Tests of lagless.link.auth and lagless.link.keys: sealing, opening, replay and freshness
checks, key derivation, key files, and the authenticated endpoint over a simulated link."""

from __future__ import annotations

import hmac
import io
import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rich.console import Console

from lagless.bench.auth import auth_rows, print_auth
from lagless.errors import ConfigError, LinkError
from lagless.link import Endpoint, SimulatedLink
from lagless.link.auth import (
    DEFAULT_WINDOW,
    TAG_SIZE,
    AuthenticatedEndpoint,
    AuthStats,
    PacketOpener,
    PacketSealer,
    ReplayWindow,
    SecretBytes,
    SessionKeys,
    _HmacSha256,
    clear_send_time,
    derive_session_key,
    derive_session_keys,
    hkdf_sha256,
    load_key_file,
    new_nonce,
)
from lagless.link.pipe import ChannelPipe
from lagless.messages import OVERHEAD, OperatorCommand, RobotState, decode, encode

PSK = bytes(range(32, 80))  # 48 bytes
NONCE_L = b"L" * 16 + bytes(range(16))
NONCE_R = b"R" * 16 + bytes(range(16))
CONTEXT = b"lagless test"
KEYS = derive_session_keys(PSK, NONCE_L, NONCE_R, CONTEXT)
COMMAND = OperatorCommand((0.01, 0.02, 0.03), (0.1, 0.2, 0.3), (1.0, 2.0, 3.0))
SEALED_SIZE = 12 + 97 + TAG_SIZE  # the clear prefix, the packet, the tag (ChaCha20-Poly1305)


def _opener(key: bytes = KEYS.forward, **kw: Any) -> PacketOpener:
    kw.setdefault("max_age", 1.0)
    return PacketOpener(key, **kw)


def _sealed(seqs: range | list[int], t: float = 0.0, key: bytes = KEYS.forward) -> list[bytes]:
    sealer = PacketSealer(key)
    return [sealer.seal(encode(COMMAND, s, t)) for s in seqs]


def _only(stats: AuthStats, **expected: int) -> None:
    """Every counter of ``stats`` is 0 except those given."""
    want = {name: 0 for name in stats.counters()}
    want.update(expected)
    assert stats.counters() == want


def _pair(link: SimulatedLink, **kw: float) -> tuple[AuthenticatedEndpoint, AuthenticatedEndpoint]:
    kw.setdefault("max_age", 1.0)
    local = AuthenticatedEndpoint.for_side(link.local, KEYS, "local", **kw)  # type: ignore[arg-type]
    remote = AuthenticatedEndpoint.for_side(link.remote, KEYS, "remote", **kw)  # type: ignore[arg-type]
    return local, remote


# -- round trips -----------------------------------------------------------------------------


def test_round_trip_through_simulated_link_both_directions() -> None:
    link = SimulatedLink.symmetric(0.1, np.random.default_rng(0))
    local, remote = _pair(link)
    assert isinstance(local, Endpoint) and isinstance(remote, Endpoint)
    got_remote, got_local = [], []
    for k in range(1000):
        t = k * 0.001
        assert local.send(OperatorCommand((t, 0.0, 0.0), (0.0,) * 3, (0.0,) * 3), t) == SEALED_SIZE  # type: ignore[arg-type]
        remote.send(RobotState((0.0, t, 0.0), (0.0,) * 3, (0.0,) * 3), t)  # type: ignore[arg-type]
        got_remote += remote.receive(t)
        got_local += local.receive(t)
    assert len(got_remote) == len(got_local) == 1000 - 50  # 50 ms one way
    assert [p.seq for p in got_remote] == list(range(950))
    assert all(isinstance(p.message, OperatorCommand) for p in got_remote)
    assert all(isinstance(p.message, RobotState) for p in got_local)
    assert [p.message.position[0] for p in got_remote] == [k * 0.001 for k in range(950)]  # type: ignore[attr-defined]
    assert {p.size for p in got_remote} == {SEALED_SIZE}
    _only(remote.auth_stats, accepted=950)
    _only(local.auth_stats, accepted=950)
    assert local.stats_out.sent_bytes == 1000 * SEALED_SIZE
    assert remote.stats_in.decode_errors == 0


def test_impaired_link_delivers_each_packet_once_and_accepts_reordering() -> None:
    link = SimulatedLink.symmetric(
        0.1, np.random.default_rng(3), jitter=0.01, loss=0.05, duplicate=0.1, reorder=0.1, reorder_delay=0.05
    )
    local, remote = _pair(link)
    got = []
    for k in range(3000):
        t = k * 0.001
        local.send(COMMAND, t)
        got += remote.receive(t)
    got += remote.receive(3.5)  # the last packets in flight, still fresh (max_age 1 s)
    seqs = [p.seq for p in got]
    fwd = link.forward.stats
    assert len(seqs) == len(set(seqs)) == fwd.sent_packets - fwd.lost
    assert seqs != sorted(seqs)  # reordered, and accepted all the same
    _only(remote.auth_stats, accepted=len(seqs), replayed=fwd.delivered_duplicates)


def test_window_accepts_any_order_within_it() -> None:
    packets = _sealed(range(200))
    inner = [encode(COMMAND, s, 0.0) for s in range(200)]
    order = list(range(200))
    random.Random(0).shuffle(order)
    opener = _opener(window=256)
    assert all(opener.open(packets[i], 0.0) == inner[i] for i in order)
    _only(opener.stats, accepted=200)


def test_tag_size_32_round_trip_and_mismatch_is_forged() -> None:
    packet = encode(COMMAND, 0, 0.0)
    hmac_only = {"cipher": "hmac-sha256"}  # the authentication-only baseline: its tag can be longer
    sealed = PacketSealer(KEYS.forward, tag_size=32, **hmac_only).seal(packet)
    assert len(sealed) == len(packet) + 32
    assert PacketOpener(KEYS.forward, max_age=1.0, tag_size=32, **hmac_only).open(sealed, 0.0) == packet
    opener = PacketOpener(KEYS.forward, max_age=1.0, **hmac_only)  # 16-byte tags
    assert opener.open(sealed, 0.0) is None
    _only(opener.stats, forged=1)
    with pytest.raises(ConfigError, match="tag is 16 bytes"):
        PacketSealer(KEYS.forward, tag_size=32)  # Poly1305's tag has one size


def test_clock_offset_shifts_the_freshness_check() -> None:
    packets = _sealed(range(3), t=100.2)  # sender's clock is 100 s ahead
    opener = _opener(max_age=0.5, max_future=0.05)
    assert opener.open(packets[0], 0.3) is None  # 99.9 s in the future without the offset
    opener.clock_offset = 100.0
    assert opener.open(packets[1], 0.3) is not None  # 0.1 s old
    assert opener.open(packets[2], 0.8) is None  # 0.6 s old
    _only(opener.stats, stale=2, accepted=1)
    with pytest.raises(ConfigError, match="clock_offset"):
        opener.clock_offset = float("nan")


# -- attacks ---------------------------------------------------------------------------------


def test_every_single_bit_flip_of_a_command_is_forged() -> None:
    (sealed,) = _sealed([7])
    opener = _opener()
    for bit in range(8 * len(sealed)):
        flipped = bytearray(sealed)
        flipped[bit // 8] ^= 1 << (bit % 8)
        assert opener.open(bytes(flipped), 0.0) is None
    _only(opener.stats, forged=8 * len(sealed))
    assert opener.open(sealed, 0.0) is not None  # the rejections did not move the window


@settings(max_examples=300, deadline=None)
@given(
    values=st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=9, max_size=9),
    seq=st.integers(0, 2**32 - 1),
    data=st.data(),
)
def test_any_bit_flip_anywhere_is_forged(values: list[float], seq: int, data: st.DataObject) -> None:
    message = RobotState(tuple(values[:3]), tuple(values[3:6]), tuple(values[6:]))  # type: ignore[arg-type]
    sealed = PacketSealer(KEYS.backward).seal(encode(message, seq, 0.0))
    bit = data.draw(st.integers(0, 8 * len(sealed) - 1))
    flipped = bytearray(sealed)
    flipped[bit // 8] ^= 1 << (bit % 8)
    opener = _opener(KEYS.backward)
    assert opener.open(bytes(flipped), 0.0) is None
    _only(opener.stats, forged=1)


def test_exact_duplicate_is_replayed() -> None:
    (sealed,) = _sealed([0])
    opener = _opener()
    assert opener.open(sealed, 0.0) is not None
    assert opener.open(sealed, 0.0) is None
    assert opener.open(sealed, 0.5) is None
    _only(opener.stats, accepted=1, replayed=2)


def test_sequence_older_than_the_window_is_replayed_even_if_never_seen() -> None:
    packets = _sealed(range(201))
    opener = _opener(window=64)
    assert opener.open(packets[200], 0.0) is not None
    assert opener.open(packets[200 - 63], 0.0) is not None  # the window's oldest slot
    assert opener.open(packets[200 - 64], 0.0) is None  # one beyond
    assert opener.open(packets[5], 0.0) is None
    _only(opener.stats, accepted=2, replayed=2)
    assert opener.window.highest == 200


def test_every_prefix_is_rejected() -> None:
    (sealed,) = _sealed([3])
    opener = _opener()
    for k in range(len(sealed)):
        assert opener.open(sealed[:k], 0.0) is None
    short = OVERHEAD + PacketSealer(KEYS.forward).tag_size  # cannot hold an empty packet and its seal
    _only(opener.stats, truncated=short, forged=len(sealed) - short)
    assert opener.open(sealed + b"\0", 0.0) is None  # one byte too many
    assert opener.stats.forged == len(sealed) - short + 1
    assert opener.open(sealed, 0.0) is not None


def test_stale_and_future_send_times_are_rejected() -> None:
    opener = _opener(max_age=0.5, max_future=0.1)
    ((old,), (edge,), (future,)) = _sealed([0], t=0.0), _sealed([1], t=1.5), _sealed([2], t=3.0)
    assert opener.open(old, 0.6) is None  # 0.6 s old
    assert opener.open(edge, 2.0) is not None  # exactly max_age old
    assert opener.open(future, 2.8) is None  # 0.2 s ahead
    _only(opener.stats, stale=2, accepted=1)


def test_send_time_exactly_max_future_ahead_is_accepted() -> None:
    opener = _opener(max_age=0.5, max_future=0.25)
    (packet,) = _sealed([0], t=1.25)
    assert opener.open(packet, 1.0) is not None


@pytest.mark.parametrize("send_time", [float("nan"), float("inf"), float("-inf")])
def test_non_finite_send_time_is_stale(send_time: float) -> None:
    (sealed,) = _sealed([0], t=send_time)
    opener = _opener()
    assert opener.open(sealed, 0.0) is None
    _only(opener.stats, stale=1)


def test_wrong_key_is_forged() -> None:
    other = derive_session_keys(bytes(48), NONCE_L, NONCE_R, CONTEXT)
    packets = _sealed(range(10), key=other.forward)
    opener = _opener()
    assert all(opener.open(p, 0.0) is None for p in packets)
    _only(opener.stats, forged=10)


def test_reflected_packet_is_forged_and_a_replayed_one_is_replayed() -> None:
    link = SimulatedLink.symmetric(0.0, np.random.default_rng(0))
    local, remote = _pair(link)
    local.send(COMMAND, 0.0)
    (wire,) = link.forward.deliver(0.0)  # taken off the wire
    link.inject("backward", wire, 0.001)  # reflected to its sender
    link.inject("forward", wire, 0.001)  # delivered,
    link.inject("forward", wire, 0.002)  # then replayed
    assert local.receive(0.001) == []
    assert len(remote.receive(0.002)) == 1
    _only(local.auth_stats, forged=1)
    _only(remote.auth_stats, accepted=1, replayed=1)


def test_reflected_with_either_key_of_the_other_direction() -> None:
    (wire,) = _sealed([0], key=KEYS.forward)
    opener = _opener(KEYS.backward)
    assert opener.open(wire, 0.0) is None
    _only(opener.stats, forged=1)


@settings(max_examples=500, deadline=None)
@given(st.binary(max_size=300))
def test_open_random_bytes_never_raises_and_counts_each(data: bytes) -> None:
    opener = _opener()
    assert opener.open(data, 0.0) is None
    assert opener.stats.rejected == 1 and opener.stats.accepted == 0


@settings(max_examples=300, deadline=None)
@given(st.binary(min_size=OVERHEAD, max_size=300), st.floats(allow_nan=True))
def test_authentic_garbage_never_raises(inner: bytes, now: float) -> None:
    sealed = PacketSealer(KEYS.forward).seal(inner)  # a sender with the key, sending garbage
    opener = _opener()
    result = opener.open(sealed, now)
    assert result is None or result == inner
    assert opener.stats.rejected + opener.stats.accepted == 1


def test_authentic_packet_that_does_not_decode_is_counted_not_raised() -> None:
    link = SimulatedLink.symmetric(0.0, np.random.default_rng(0))
    local, remote = _pair(link)
    bad = bytearray(encode(COMMAND, 1000, 0.0))
    bad[0:2] = b"XX"  # bad magic, under a valid tag
    link.inject("forward", PacketSealer(KEYS.forward).seal(bytes(bad)), 0.0)
    local.send(COMMAND, 0.0)
    assert len(remote.receive(0.0)) == 1
    assert remote.stats_in.decode_errors == 1


# -- replay window against a plain reference --------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 70), st.lists(st.integers(0, 300), max_size=200))
def test_replay_window_matches_a_set_reference(size: int, seqs: list[int]) -> None:
    window = ReplayWindow(size)
    seen: set[int] = set()
    top = -1
    for seq in seqs:
        new = seq not in seen and seq > top - size
        assert window.check(seq) == new
        if new:
            window.mark(seq)
            seen.add(seq)
            top = max(top, seq)
    assert window.highest == top


def test_replay_window_jump_far_ahead_stays_small() -> None:
    window = ReplayWindow(DEFAULT_WINDOW)
    window.mark(0)
    window.mark(2**32 - 1)
    assert window.check(2**32 - 2) and not window.check(2**32 - 1) and not window.check(0)
    assert window._bits.bit_length() <= DEFAULT_WINDOW


# -- keys ------------------------------------------------------------------------------------


def test_hkdf_matches_rfc5869_vectors() -> None:
    # RFC 5869, appendix A.1 and A.3 (SHA-256).
    okm = hkdf_sha256(bytes([0x0B] * 22), salt=bytes(range(13)), info=bytes(range(0xF0, 0xFA)), length=42)
    assert okm.hex() == (
        "3cb25f25faacd57a90434f64d0362f2a2d2d0a90cf1a5a4c5db02d56ecc4c5bf34007208d5b887185865"
    )
    okm = hkdf_sha256(bytes([0x0B] * 22), salt=b"", info=b"", length=42)
    assert okm.hex() == (
        "8da4e775a563c18f715f802a063c5a31b8a11f5c5ee1879ec3454e5f3c738d2d9d201395faa4b61a96c8"
    )


@settings(max_examples=200, deadline=None)
@given(st.binary(min_size=32, max_size=200), st.binary(max_size=300))
def test_precomputed_hmac_matches_the_standard_library(key: bytes, data: bytes) -> None:
    assert _HmacSha256(key).digest(data) == hmac.digest(key, data, "sha256")


def test_keys_differ_per_direction_nonce_context_and_psk() -> None:
    keys = {
        KEYS.forward,
        KEYS.backward,
        *derive_session_keys(PSK, NONCE_R, NONCE_L, CONTEXT),
        *derive_session_keys(PSK, NONCE_L, b"r" * 32, CONTEXT),
        *derive_session_keys(PSK, b"l" * 32, NONCE_R, CONTEXT),
        *derive_session_keys(PSK, NONCE_L, NONCE_R, b"other"),
        *derive_session_keys(bytes(32), NONCE_L, NONCE_R, CONTEXT),
    }
    assert len(keys) == 12
    assert all(isinstance(k, SecretBytes) and len(k) == 32 for k in keys)
    assert derive_session_keys(PSK, NONCE_L, NONCE_R, CONTEXT) == KEYS  # deterministic
    assert derive_session_key(PSK, NONCE_L, NONCE_R, CONTEXT, direction="backward") == KEYS.backward


def test_length_prefixes_make_nonce_boundaries_unambiguous() -> None:
    a = derive_session_keys(PSK, b"x" * 16, b"y" * 17, CONTEXT)
    b = derive_session_keys(PSK, b"x" * 16 + b"y", b"y" * 16, CONTEXT)
    assert a.forward != b.forward


def test_both_sides_agree_on_their_keys() -> None:
    local_send, local_receive = KEYS.for_side("local")
    remote_send, remote_receive = KEYS.for_side("remote")
    assert local_send == remote_receive == KEYS.forward
    assert remote_send == local_receive == KEYS.backward
    with pytest.raises(ConfigError, match="local, remote"):
        KEYS.for_side("master")


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((b"short", NONCE_L, NONCE_R, CONTEXT), "psk is 5 bytes"),
        ((PSK, b"n" * 15, NONCE_R, CONTEXT), "nonce_local is 15 bytes"),
        ((PSK, NONCE_L, b"n" * 3, CONTEXT), "nonce_remote is 3 bytes"),
        ((PSK, NONCE_L, NONCE_L, CONTEXT), "equal"),
        ((PSK, NONCE_L, NONCE_R, "text"), "context must be bytes"),
        (("psk" * 20, NONCE_L, NONCE_R, CONTEXT), "psk must be bytes"),
    ],
)
def test_derivation_refuses_bad_input(args: tuple[object, ...], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        derive_session_keys(*args)  # type: ignore[arg-type]


def test_derivation_refuses_a_bad_direction() -> None:
    with pytest.raises(ConfigError, match="forward, backward"):
        derive_session_key(PSK, NONCE_L, NONCE_R, CONTEXT, direction="up")


def test_new_nonce_is_fresh() -> None:
    assert len(new_nonce()) == 32 and new_nonce() != new_nonce()
    with pytest.raises(ConfigError, match="nonce size"):
        new_nonce(8)


# -- key files -------------------------------------------------------------------------------

KEY = bytes(range(100, 140))  # 40 bytes


@pytest.mark.parametrize(
    "content",
    [
        KEY.hex().encode(),
        KEY.hex().upper().encode() + b"\n",
        b"0x" + KEY.hex().encode() + b"\r\n",
        b"\n".join(KEY.hex().encode()[i : i + 16] for i in range(0, 80, 16)) + b"\n",  # xxd -p style
        KEY,  # raw bytes
    ],
)
def test_load_key_file_reads_hex_or_raw(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "key"
    path.write_bytes(content)
    key = load_key_file(path)
    assert key == KEY and isinstance(key, SecretBytes)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"", "holds 0 bytes"),
        (bytes(range(200, 231)), "holds 31 bytes"),  # raw, one short
        (bytes(range(31)).hex().encode() + b"\n", "holds 31 bytes"),  # hex, one short
        (KEY.hex().encode()[:-1], "odd number of hex digits"),
        (bytes(5000), "larger than 4096"),
    ],
)
def test_load_key_file_refuses_bad_files(tmp_path: Path, content: bytes, match: str) -> None:
    path = tmp_path / "key"
    path.write_bytes(content)
    with pytest.raises(ConfigError, match=match) as info:
        load_key_file(path)
    assert "\n" not in str(info.value)
    if content:
        assert content.hex()[:16] not in str(info.value)
        assert repr(content[:8])[2:-1] not in str(info.value)


def test_load_key_file_refuses_missing_files_and_directories(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        load_key_file(tmp_path / "absent")
    with pytest.raises(ConfigError, match="cannot be read"):
        load_key_file(tmp_path)


def _leaks(text: str, key: bytes) -> bool:
    forms = (key.hex(), key.hex().upper(), repr(bytes(key)), key[:8].hex(), repr(bytes(key[:8]))[2:-1])
    return any(form in text for form in forms)


def test_no_key_appears_in_repr_str_or_errors(tmp_path: Path) -> None:
    path = tmp_path / "key"
    path.write_text(PSK.hex())
    psk = load_key_file(path)
    keys = derive_session_keys(psk, NONCE_L, NONCE_R, CONTEXT)
    link = SimulatedLink.symmetric(0.0, np.random.default_rng(0))
    local, _ = _pair(link)
    sealer, opener = PacketSealer(keys.forward), _opener(keys.backward)
    objects: list[object] = [psk, keys, *keys, sealer, opener, local, local.sealer._mac, opener.stats]
    texts = [f(o) for o in objects for f in (repr, str, lambda o: f"{o}", lambda o: f"{o!r:>200}")]
    texts.append(repr(ChannelPipe(link.forward, link.backward)))
    for bad in (psk[:31], "text"):
        for build in (PacketSealer, lambda k: _opener(k)):
            with pytest.raises(ConfigError) as info:
                build(bad)  # type: ignore[arg-type, operator]
            texts.append(str(info.value))
    for text in texts:
        for key in (psk, *keys):
            assert not _leaks(text, key), text
    assert "hidden" in repr(psk) and "hidden" in repr(keys) and "hidden" in repr(sealer)


# -- validation ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"max_age": 0.0}, "max_age must be a finite number of seconds > 0"),
        ({"max_age": float("inf")}, "max_age"),
        ({"max_future": -0.1}, "max_future must be a finite number of seconds >= 0"),
        ({"window": 0}, "window must be an integer in 1..65536"),
        ({"window": 2.5}, "window"),
        ({"tag_size": 8}, "tag_size must be an integer in 16..32"),
        ({"clock_offset": float("nan")}, "clock_offset"),
    ],
)
def test_opener_refuses_bad_config(kw: dict[str, Any], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        _opener(KEYS.forward, **kw)


def test_sealer_refuses_short_keys_and_repeated_sequence_numbers() -> None:
    with pytest.raises(ConfigError, match="key is 16 bytes, at least 32"):
        PacketSealer(bytes(16))
    sealer = PacketSealer(KEYS.forward)
    sealer.seal(encode(COMMAND, 5, 0.0))
    for seq in (5, 4):
        with pytest.raises(LinkError, match="does not exceed the last sealed"):
            sealer.seal(encode(COMMAND, seq, 0.0))
    with pytest.raises(LinkError, match="cannot seal 10 bytes"):
        sealer.seal(bytes(10))


def test_endpoint_sequence_wrap_is_refused() -> None:
    link = SimulatedLink.symmetric(0.0, np.random.default_rng(0))
    local, _ = _pair(link)
    local._seq = 2**32 - 1
    local.send(COMMAND, 0.0)
    with pytest.raises(LinkError, match="re-key"):
        local.send(COMMAND, 0.0)  # 2**32 wraps to 0 in the header


def test_endpoint_refuses_a_message_level_inner() -> None:
    class MessageOnly:
        def send(self, message: object, t: float) -> int:
            return 0

    with pytest.raises(ConfigError, match="PacketPipe"):
        AuthenticatedEndpoint(MessageOnly(), PacketSealer(KEYS.forward), _opener())  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="sealer must be a PacketSealer"):
        link = SimulatedLink.symmetric(0.0, np.random.default_rng(0))
        AuthenticatedEndpoint(link.local, object(), _opener())  # type: ignore[arg-type]


def test_session_keys_is_a_tuple_of_secrets() -> None:
    keys = SessionKeys(SecretBytes(bytes(32)), SecretBytes(bytes(range(32))))
    assert keys.for_side("remote")[0] == bytes(range(32))


def test_decode_of_an_opened_packet_is_the_original() -> None:
    (sealed,) = _sealed([9], t=0.25)
    packet = decode(_opener().open(sealed, 0.25) or b"")
    assert packet.seq == 9 and packet.send_time == 0.25 and packet.message == COMMAND


# -- bench -----------------------------------------------------------------------------------


def test_bench_rows_and_table() -> None:
    rows = auth_rows(200)
    ciphers = rows["ciphers"]
    assert rows["packet_bytes"] == 97 and ciphers["chacha20-poly1305"]["sealed_bytes"] == SEALED_SIZE
    assert ciphers["hmac-sha256"]["sealed_bytes"] == 97 + TAG_SIZE
    for cipher in ciphers.values():
        for name in ("seal", "open"):
            assert cipher[name]["p50_us"] > 0 and cipher[name]["p99_us"] >= cipher[name]["p50_us"]
    out = io.StringIO()
    print_auth(Console(file=out, width=120), rows)
    assert "seal" in out.getvalue() and "open" in out.getvalue()


# -- secrecy ---------------------------------------------------------------------------------


def test_a_sealed_packet_shows_nothing_but_its_counter_and_size() -> None:
    """ChaCha20-Poly1305: no byte of the packet's header or payload is in the sealed bytes (its
    type and values hidden), the clear prefix is the counter and the send time (its timing),
    and the same packet sealed under the other direction's key differs everywhere after it."""
    packet = encode(COMMAND, 7, 12.5)
    sealed = PacketSealer(KEYS.forward).seal(packet)
    assert len(sealed) == 12 + len(packet) + TAG_SIZE and sealed[:4] == (7).to_bytes(4, "little")
    assert clear_send_time(sealed) == 12.5  # the timing, for the receiving end's emulation
    body = sealed[12:]
    assert packet[:2] not in body and COMMAND.payload()[:8] not in body and packet not in sealed
    with pytest.raises(Exception):  # noqa: B017 - not a packet to anyone without the key
        decode(sealed)
    other = PacketSealer(KEYS.backward).seal(packet)
    assert other[:12] == sealed[:12] and sum(a == b for a, b in zip(other[12:], body, strict=True)) < 10
    assert _opener().open(other, 13.0) is None  # a reflected packet: the other key's


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 12 + 97 + TAG_SIZE - 1), st.integers(1, 255))
def test_any_flipped_bit_of_a_sealed_packet_is_forged(position: int, flip: int) -> None:
    (sealed,) = _sealed([5])
    tampered = bytearray(sealed)
    tampered[position] ^= flip
    opener = _opener()
    assert opener.open(bytes(tampered), 0.0) is None
    _only(opener.stats, forged=1)


def test_the_authentication_only_baseline_still_round_trips() -> None:
    link = SimulatedLink.symmetric(0.0, np.random.default_rng(0))
    local, remote = _pair(link, cipher="hmac-sha256")  # type: ignore[arg-type]
    assert local.send(COMMAND, 0.0) == 97 + TAG_SIZE
    (got,) = remote.receive(0.001)
    assert got.message == COMMAND and got.size == 97 + TAG_SIZE

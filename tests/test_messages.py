import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.errors import DecodeError, LaglessError
from lagless.messages import (
    OVERHEAD,
    PROTOCOL_VERSION,
    EnergyReport,
    Heartbeat,
    ModelUpdate,
    NewestOnly,
    OperatorCommand,
    Packet,
    PodPose,
    RobotState,
    StartKind,
    StartSync,
    TaskCommand,
    WaveBackward,
    WaveForward,
    decode,
    encode,
    message_types,
)

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
vec3 = st.tuples(finite, finite, finite)
messages = st.one_of(
    st.builds(OperatorCommand, vec3, vec3, vec3, st.booleans()),
    st.builds(RobotState, vec3, vec3, vec3),
    st.builds(TaskCommand, vec3, vec3, st.booleans()),
    st.builds(EnergyReport, st.floats(0.0, 1e300)),
    st.builds(
        ModelUpdate,
        st.text(max_size=40),
        st.integers(0, 2**32 - 1),
        st.lists(finite, max_size=50).map(tuple),
        st.binary(max_size=500),
    ),
)


@given(messages, st.integers(0, 2**32 - 1), finite)
def test_round_trip(message, seq, send_time):
    data = encode(message, seq, send_time)
    packet = decode(data)
    assert packet.message == message
    assert packet.seq == seq
    assert packet.send_time == send_time
    assert packet.size == len(data)


def test_header_layout():
    data = encode(RobotState((1.0, 2.0, 3.0), (0.0, 0.0, 0.0), (0.0, 0.0, -1.0)), 7, 0.25)
    magic, version, type_id, seq, send_time, length = struct.unpack_from("<2sBBIdI", data)
    assert (magic, version, type_id, seq, send_time, length) == (b"LL", PROTOCOL_VERSION, 2, 7, 0.25, 72)
    assert len(data) == OVERHEAD + 72
    assert set(message_types()) >= {1, 2, 3, 4}


def test_large_model_update():
    blob = bytes(range(256)) * 4000
    update = ModelUpdate("points", 5, tuple(float(i) for i in range(10000)), blob)
    assert decode(encode(update, 1, 2.0)).message == update


@given(st.binary(max_size=300))
def test_garbage_raises_the_package_error(data):
    try:
        decode(data)
    except DecodeError:
        pass


@given(messages, st.data())
@settings(max_examples=200)
def test_any_corruption_is_detected(message, data):
    packet = bytearray(encode(message, 3, 1.5))
    index = data.draw(st.integers(0, len(packet) - 1))
    flip = data.draw(st.integers(1, 255))
    packet[index] ^= flip
    with pytest.raises(DecodeError):
        decode(bytes(packet))


@given(messages, st.data())
def test_truncation_is_detected(message, data):
    packet = encode(message, 3, 1.5)
    cut = data.draw(st.integers(0, len(packet) - 1))
    with pytest.raises(DecodeError):
        decode(packet[:cut])


def _with_header(data: bytes, **fields: int) -> bytes:
    magic, version, type_id, seq, send_time, length = struct.unpack_from("<2sBBIdI", data)
    values = {"version": version, "type_id": type_id, "length": length} | fields
    head = struct.pack(
        "<2sBBIdI", magic, values["version"], values["type_id"], seq, send_time, values["length"]
    )
    return head + data[len(head) :]


def test_specific_rejections():
    good = encode(RobotState((0.0,) * 3, (0.0,) * 3, (0.0,) * 3), 1, 0.0)
    with pytest.raises(DecodeError, match="version"):
        decode(_with_header(good, version=PROTOCOL_VERSION + 1))
    with pytest.raises(DecodeError, match="unknown message type"):
        decode(_with_header(good, type_id=250))
    with pytest.raises(DecodeError, match="MAX_PAYLOAD"):
        decode(_with_header(good, length=2**31))
    with pytest.raises(DecodeError, match="declares"):
        decode(good + b"extra")
    with pytest.raises(DecodeError, match="magic"):
        decode(b"XX" + good[2:])
    assert issubclass(DecodeError, LaglessError) and issubclass(DecodeError, ValueError)


def test_non_finite_values_are_refused():
    bad = encode(RobotState((float("nan"), 0.0, 0.0), (0.0,) * 3, (0.0,) * 3), 1, 0.0)
    with pytest.raises(DecodeError, match="non-finite"):
        decode(bad)
    with pytest.raises(DecodeError, match="send time"):
        decode(encode(RobotState((0.0,) * 3, (0.0,) * 3, (0.0,) * 3), 1, float("inf")))


# --- NewestOnly: the one newest-by-send-time filter of every side --------------------------------

_KINDS = {"command": OperatorCommand, "state": RobotState}


def _packet(kind: str, send_time: float) -> Packet:
    zero = (0.0, 0.0, 0.0)
    message = OperatorCommand(zero, zero, zero) if kind == "command" else RobotState(zero, zero, zero)
    return Packet(seq=0, send_time=send_time, message=message, size=0)


@given(
    st.lists(
        st.tuples(st.sampled_from(sorted(_KINDS)), st.floats(-10.0, 10.0, allow_nan=False)),
        max_size=40,
    )
)
def test_newest_only_passes_exactly_the_packets_newer_than_all_passed_before(
    arrivals: list[tuple[str, float]],
) -> None:
    kept = NewestOnly(OperatorCommand)
    newest = float("-inf")
    for kind, send_time in arrivals:
        packet = _packet(kind, send_time)
        expected = kind == "command" and send_time > newest  # the plain rule, written out
        if expected:
            newest = send_time
        taken = kept.take(packet)
        assert (taken is packet.message) if expected else (taken is None)
    assert kept.newest_send_time == newest


def test_newest_only_takes_several_kinds_with_one_clock_and_needs_one() -> None:
    kept = NewestOnly[OperatorCommand | RobotState](OperatorCommand, RobotState)
    assert kept.take(_packet("state", 1.0)) is not None
    assert kept.take(_packet("command", 0.5)) is None  # older than the state before it
    assert kept.take(_packet("command", 1.5)) is not None
    with pytest.raises(ValueError, match="at least one"):
        NewestOnly()


# --- one table: every type known to every process -----------------------------------------------


def _one_of_each() -> list[object]:
    from lagless.link.handshake_messages import Ping, Pong, Refusal, RefusalReason, Welcome

    zero = (0.0, 0.0, 0.0)
    return [
        OperatorCommand((0.1, 0.2, 0.3), zero, zero),
        RobotState(zero, (1.0, 2.0, 3.0), zero),
        ModelUpdate("plane", 7, (1.0, 2.0), b"blob"),
        TaskCommand((0.1, 0.0, 0.0), (0.0, 0.0, -2.0), True),
        WaveForward((0.5, 0.0, 0.0)),
        WaveBackward((0.0, -0.5, 0.0)),
        PodPose(1.5, 0.2, -0.1, 0.3),
        EnergyReport(0.25),
        Welcome(bytes(range(16)), bytes(16)),
        Refusal(RefusalReason.SCENARIO, bytes(16), "other scenario"),
        Ping(3, 1.0, True),
        Pong(3, 1.0, 1.1, 1.2, True),
        StartSync(StartKind.START, 12.5),
        Heartbeat(),
    ]


def test_every_message_type_is_in_the_table_under_its_own_id() -> None:
    types = message_types()
    assert sorted(types) == [1, 2, 3, 4, 10, 11, 12, 13, 20, 21, 22, 23, 24, 25, 30]
    assert all(cls.TYPE_ID == type_id for type_id, cls in types.items())
    sampled = {type(m).TYPE_ID for m in _one_of_each()}
    assert set(types) - sampled == {20}  # Hello is built by the handshake (test_handshake)


def test_a_process_that_imports_only_the_messages_decodes_every_type() -> None:
    import subprocess
    import sys

    packets = [encode(m, seq, 0.25 * seq).hex() for seq, m in enumerate(_one_of_each())]
    child = (
        "import sys\n"
        "from lagless.messages import decode\n"
        "assert not [m for m in sys.modules if m.startswith(('lagless.link', 'lagless.systems',"
        " 'lagless.safety', 'lagless.live'))]\n"
        "for text in sys.argv[1:]:\n"
        "    print(repr(decode(bytes.fromhex(text)).message))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", child, *packets], capture_output=True, text=True, timeout=60, check=False
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == [repr(m) for m in _one_of_each()]


@pytest.mark.parametrize("energy", [-1e-9, float("nan"), float("inf")])
def test_an_energy_report_must_be_a_finite_energy_of_at_least_zero(energy: float) -> None:
    data = encode(EnergyReport(0.0), 1, 0.0)
    body = data[: -4 - 8] + struct.pack("<d", energy)
    import zlib

    forged = body + struct.pack("<I", zlib.crc32(body))
    with pytest.raises(DecodeError, match="EnergyReport"):
        decode(forged)

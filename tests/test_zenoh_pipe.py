"""Tests of lagless.link.zenoh_pipe: configuration building (endpoints, key expressions, TLS),
and real Zenoh sessions over loopback, each bounded to a few seconds: bytes and messages both
ways, authentication against a third session's forged packets, the receiver-side emulated
delay and the seeded loss pattern, clean errors and closing."""

from __future__ import annotations

import json
import socket
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pytest

from lagless.errors import ConfigError, LinkError
from lagless.link import (
    Channel,
    ChannelConfig,
    Endpoint,
    GilbertElliott,
    PacketPipe,
    PipeEndpoint,
    derive_session_keys,
)
from lagless.link.auth import PacketSealer
from lagless.messages import OperatorCommand, Packet, RobotState, encode

zenoh = pytest.importorskip("zenoh")

from lagless.link.zenoh_pipe import (  # noqa: E402
    EndpointAddress,
    TlsConfig,
    ZenohPipe,
    _matched,
    key_expr,
    parse_endpoint,
    zenoh_config,
)

KEYS = derive_session_keys(bytes(range(32, 80)), b"L" * 32, b"R" * 32, b"lagless zenoh test")
COMMAND = OperatorCommand((0.01, 0.02, 0.03), (0.1, 0.2, 0.3), (1.0, 2.0, 3.0))
STATE = RobotState((0.1, 0.0, 0.2), (0.0, 0.0, 0.0), (0.0, 0.0, -5.0))
DELAY = 0.5  # emulated one-way delay [s]
DELAY_TOLERANCE = 0.1  # a packet may come this much later than the emulated delay [s]

T = TypeVar("T")


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A port that nothing on 127.0.0.1 uses right now (Zenoh cannot listen on port 0 and say
    which port it got)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def open_pair(
    endpoint: str,
    session: str,
    *,
    impairments: ChannelConfig | None = None,
    rng: np.random.Generator | None = None,
    clock: Callable[[], float] | None = None,
    congestion: str = "drop",
) -> tuple[ZenohPipe, ZenohPipe]:
    """(local, remote): the remote side listens on ``endpoint`` (with the receiver-side
    impairments given), the local side connects."""
    remote = ZenohPipe(
        endpoint, mode="listen", side="remote", session=session, impairments=impairments, rng=rng, clock=clock
    )
    local: ZenohPipe | None = None
    try:
        local = ZenohPipe(
            endpoint, mode="connect", side="local", session=session, connect_timeout=2.0,
            congestion=congestion,
        )  # fmt: skip
        local.wait_for_peer(2.0)
        remote.wait_for_peer(2.0)
    except BaseException:
        if local is not None:
            local.close()
        remote.close()
        raise
    return local, remote


@pytest.fixture
def tcp_pair() -> Iterator[tuple[ZenohPipe, ZenohPipe]]:
    local, remote = open_pair(f"tcp/127.0.0.1:{free_port()}", "pair", congestion="block")
    with local, remote:
        yield local, remote


def collect(receive: Callable[[float], list[T]], n: int, timeout: float = 2.0) -> list[T]:
    """Poll ``receive(now)`` (now: time.monotonic [s]) until ``n`` items came or ``timeout`` [s]."""
    got: list[T] = []
    deadline = time.monotonic() + timeout
    while len(got) < n and time.monotonic() < deadline:
        got.extend(receive(time.monotonic()))
        time.sleep(0.0005)
    return got


# -- configuration ---------------------------------------------------------------------------


def test_parse_endpoint() -> None:
    assert parse_endpoint("tcp/127.0.0.1:7447") == EndpointAddress("tcp", "127.0.0.1", 7447)
    assert str(parse_endpoint("udp/[::1]:9000")) == "udp/[::1]:9000"
    assert parse_endpoint("tls/robot.example:7447").host == "robot.example"


@pytest.mark.parametrize(
    "bad",
    ["", "tcp/127.0.0.1", "127.0.0.1:7447", "foo/127.0.0.1:7447", "tcp/127.0.0.1:0", "tcp/127.0.0.1:70000",
     "tcp/:7447", "tcp/a b:7447", "tcp/127.0.0.1:7447/x", "TCP/127.0.0.1:7447", 7447],
)  # fmt: skip
def test_bad_endpoint_is_a_one_line_config_error(bad: object) -> None:
    with pytest.raises(ConfigError, match=r"PROTOCOL/HOST:PORT with PROTOCOL one of tcp, udp, tls") as e:
        parse_endpoint(bad)  # type: ignore[arg-type]
    assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match="PROTOCOL/HOST:PORT"):
        ZenohPipe(bad, mode="listen", side="remote")  # type: ignore[arg-type]


def test_key_expressions() -> None:
    assert key_expr("run1", "forward") == "lagless/run1/forward"
    assert key_expr("a.b-c_d", "backward") == "lagless/a.b-c_d/backward"
    for bad in ("", "a/b", "a*", "$x", "a b", "a?b"):
        with pytest.raises(ConfigError, match="session must be"):
            key_expr(bad, "forward")
    with pytest.raises(ConfigError, match="direction must be one of forward, backward"):
        key_expr("run1", "up")


def test_zenoh_config_listen_and_connect() -> None:
    listen = zenoh_config("tcp/127.0.0.1:7447", "listen")
    assert listen["mode"] == "peer"
    assert listen["scouting"] == {"multicast": {"enabled": False}, "gossip": {"enabled": False}}
    assert listen["listen"]["endpoints"] == ["tcp/127.0.0.1:7447"]
    assert listen["connect"]["endpoints"] == []
    connect = zenoh_config("udp/10.0.0.2:9000", "connect", connect_timeout=1.5)
    assert connect["listen"]["endpoints"] == []
    assert connect["connect"]["endpoints"] == ["udp/10.0.0.2:9000"]
    assert connect["connect"]["timeout_ms"] == 1500
    assert "transport" not in connect
    for cfg in (listen, connect):  # Zenoh accepts both
        z = zenoh.Config.from_json5(json.dumps(cfg))
        assert json.loads(z.get_json("scouting/multicast/enabled")) is False
    with pytest.raises(ConfigError, match="mode must be one of listen, connect"):
        zenoh_config("tcp/127.0.0.1:7447", "serve")
    with pytest.raises(ConfigError, match="connect_timeout"):
        zenoh_config("tcp/127.0.0.1:7447", "connect", connect_timeout=0)


def _pem_files(tmp_path: Path) -> tuple[Path, Path, Path]:
    paths = tuple(tmp_path / name for name in ("ca.pem", "cert.pem", "key.pem"))
    for p in paths:
        p.write_text("-----BEGIN PLACEHOLDER-----\n")
    return paths  # type: ignore[return-value]


def test_tls_config_goes_into_zenoh_settings(tmp_path: Path) -> None:
    ca, cert, key = _pem_files(tmp_path)
    tls = TlsConfig(root_ca=ca, certificate=cert, private_key=key)
    listen = zenoh_config("tls/localhost:7447", "listen", tls=tls)["transport"]["link"]["tls"]
    assert listen == {
        "enable_mtls": False,
        "verify_name_on_connect": True,
        "root_ca_certificate": str(ca),
        "listen_certificate": str(cert),
        "listen_private_key": str(key),
    }
    client = TlsConfig(root_ca=str(ca), verify_name=False)
    connect = zenoh_config("tls/localhost:7447", "connect", tls=client)["transport"]["link"]["tls"]
    assert connect == {"enable_mtls": False, "verify_name_on_connect": False, "root_ca_certificate": str(ca)}
    mutual = zenoh_config("tls/localhost:7447", "connect", tls=TlsConfig(ca, cert, key, mutual=True))
    settings = mutual["transport"]["link"]["tls"]
    assert settings["enable_mtls"] is True
    assert settings["connect_certificate"] == str(cert)
    assert settings["connect_private_key"] == str(key)
    z = zenoh.Config.from_json5(json.dumps(mutual))  # Zenoh accepts the keys
    assert json.loads(z.get_json("transport/link/tls/connect_private_key")) == str(key)


def test_tls_config_errors(tmp_path: Path) -> None:
    ca, cert, key = _pem_files(tmp_path)
    with pytest.raises(ConfigError, match="endpoint tls/localhost:7447 is TLS: give a TlsConfig"):
        zenoh_config("tls/localhost:7447", "connect")
    with pytest.raises(ConfigError, match="a TlsConfig needs a tls/HOST:PORT endpoint"):
        zenoh_config("tcp/localhost:7447", "connect", tls=TlsConfig(root_ca=ca))
    with pytest.raises(ConfigError, match=r"TlsConfig\.root_ca is needed to connect"):
        zenoh_config("tls/localhost:7447", "connect", tls=TlsConfig())
    with pytest.raises(ConfigError, match=r"TlsConfig\.certificate is needed to listen"):
        zenoh_config("tls/localhost:7447", "listen", tls=TlsConfig(root_ca=ca))
    with pytest.raises(ConfigError, match=r"TlsConfig\.root_ca is needed to listen with mutual TLS"):
        zenoh_config("tls/localhost:7447", "listen", tls=TlsConfig(None, cert, key, mutual=True))
    with pytest.raises(ConfigError, match="no such file"):
        zenoh_config("tls/localhost:7447", "connect", tls=TlsConfig(root_ca=tmp_path / "missing.pem"))
    with pytest.raises(ConfigError, match="give both or neither"):
        TlsConfig(root_ca=ca, certificate=cert)
    with pytest.raises(ConfigError, match="mutual must be a bool"):
        TlsConfig(mutual="yes")  # type: ignore[arg-type]


def test_pipe_arguments_are_checked() -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    with pytest.raises(ConfigError, match="side must be one of local, remote"):
        ZenohPipe(ep, mode="listen", side="master")
    with pytest.raises(ConfigError, match="congestion must be one of drop, block, got 'wait'"):
        ZenohPipe(ep, mode="listen", side="remote", congestion="wait")
    with pytest.raises(ConfigError, match="impairments need rng"):
        ZenohPipe(ep, mode="listen", side="remote", impairments=ChannelConfig(delay=0.1))
    with pytest.raises(ConfigError, match="impairments must be a ChannelConfig"):
        ZenohPipe(ep, mode="listen", side="remote", impairments={"delay": 0.1})  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="pipe must be a PacketPipe"):
        PipeEndpoint(object())  # type: ignore[arg-type]


# -- live sessions over loopback -------------------------------------------------------------


@pytest.mark.flaky(reruns=2, reruns_delay=1)  # wall clock: a stalled machine may drop a packet
def test_bytes_round_trip_both_directions(tcp_pair: tuple[ZenohPipe, ZenohPipe]) -> None:
    local, remote = tcp_pair
    assert isinstance(local, PacketPipe)
    assert (local.key_out, local.key_in) == (remote.key_in, remote.key_out)
    assert local.key_out.endswith("/forward") and remote.key_out.endswith("/backward")
    forward = [bytes([i]) * (i + 1) for i in range(20)]
    for i, data in enumerate(forward):
        local.send_bytes(data, 0.001 * i)
    remote.send_bytes(b"back", 0.0)
    assert collect(remote.receive_bytes, 20) == forward
    assert collect(local.receive_bytes, 1) == [b"back"]
    assert local.stats_out.sent_packets == 20 and local.stats_out.sent_bytes == sum(map(len, forward))
    assert remote.stats_in.delivered_packets == 20 and remote.stats_in.delivered_bytes == 210
    assert local.stats_in.delivered_packets == 1 and remote.stats_out.sent_packets == 1


def test_udp_round_trip() -> None:
    local, remote = open_pair(f"udp/127.0.0.1:{free_port(socket.SOCK_DGRAM)}", "udp")
    with local, remote:
        local.send_bytes(b"over udp", 0.0)
        remote.send_bytes(b"and back", 0.0)
        assert collect(remote.receive_bytes, 1) == [b"over udp"]
        assert collect(local.receive_bytes, 1) == [b"and back"]


def test_messages_round_trip_through_the_endpoint(tcp_pair: tuple[ZenohPipe, ZenohPipe]) -> None:
    local_pipe, remote_pipe = tcp_pair
    local, remote = local_pipe.message_endpoint(), remote_pipe.message_endpoint()
    assert isinstance(local, Endpoint)
    t = time.monotonic()
    assert local.send(COMMAND, t) == len(encode(COMMAND, 0, t))
    local.send(COMMAND, t + 0.001)
    remote.send(STATE, t)
    remote_pipe.send_bytes(b"not a packet", t)  # dropped and counted, not raised
    got = collect(remote.receive, 2)
    assert [(p.seq, p.send_time, p.message) for p in got] == [(0, t, COMMAND), (1, t + 0.001, COMMAND)]
    back = collect(local.receive, 1)
    deadline = time.monotonic() + 2.0
    while local.stats_in.decode_errors == 0 and time.monotonic() < deadline:
        assert local.receive(time.monotonic()) == []
        time.sleep(0.0005)
    assert [p.message for p in back] == [STATE]
    assert local.stats_in.decode_errors == 1


def test_authenticated_endpoints_reject_a_third_sessions_forgery() -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    local_pipe, remote_pipe = open_pair(endpoint, "auth")
    forger = zenoh.open(zenoh.Config.from_json5(json.dumps(zenoh_config(endpoint, "connect"))))
    try:
        local = local_pipe.authenticated_endpoint(KEYS, max_age=1.0)
        remote = remote_pipe.authenticated_endpoint(KEYS, max_age=1.0)
        publisher = forger.declare_publisher(key_expr("auth", "forward"))
        deadline = time.monotonic() + 2.0
        while not _matched(publisher) and time.monotonic() < deadline:
            time.sleep(0.001)
        t = time.monotonic()
        local.send(COMMAND, t)
        remote.send(STATE, t)
        # The forger knows the format but not the key: a packet sealed with the other
        # direction's key (as a reflection would be), one with a made-up key, and garbage.
        publisher.put(PacketSealer(KEYS.backward).seal(encode(COMMAND, 1, t)))
        publisher.put(PacketSealer(bytes(32)).seal(encode(COMMAND, 2, t)))
        publisher.put(b"\x00" * 10)
        got: list[Packet] = []
        deadline = time.monotonic() + 2.0
        while remote.auth_stats.accepted + remote.auth_stats.rejected < 4 and time.monotonic() < deadline:
            got.extend(remote.receive(time.monotonic()))
            time.sleep(0.0005)
        assert [(p.seq, p.message) for p in got] == [(0, COMMAND)]
        assert remote.auth_stats.counters() == {
            "forged": 2, "replayed": 0, "stale": 0, "truncated": 1, "accepted": 1,
        }  # fmt: skip
        assert [p.message for p in collect(local.receive, 1)] == [STATE]
    finally:
        forger.close()
        local_pipe.close()
        remote_pipe.close()


def test_receiver_side_emulated_delay_is_honoured() -> None:
    """A packet comes out DELAY after it arrived, so DELAY to DELAY + DELAY_TOLERANCE after it
    was sent over loopback."""
    cfg = ChannelConfig(delay=DELAY)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    local, remote = open_pair(
        endpoint, "delay", impairments=cfg, rng=np.random.default_rng(1), clock=time.monotonic
    )
    with local, remote:
        latencies = []
        for i in range(3):
            sent = time.monotonic()
            local.send_bytes(bytes([i]), sent)
            assert remote.receive_bytes(time.monotonic()) == []  # still in the emulated delay
            got = collect(remote.receive_bytes, 1, timeout=DELAY + 1.0)
            latencies.append(time.monotonic() - sent)
            assert got == [bytes([i])]
        assert all(DELAY <= d < DELAY + DELAY_TOLERANCE for d in latencies), latencies
        assert remote.stats_in.latencies == pytest.approx([DELAY] * 3, abs=1e-9)


@pytest.mark.flaky(reruns=2, reruns_delay=1)  # wall clock: a stalled machine may drop a packet
def test_seeded_loss_gives_the_simulated_channels_pattern() -> None:
    cfg = ChannelConfig(loss=0.2, burst=GilbertElliott(p_good_to_bad=0.05, p_bad_to_good=0.3))
    n = 300
    payloads = [i.to_bytes(2, "big") for i in range(n)]
    reference = Channel(cfg, np.random.default_rng(2024))
    for i, data in enumerate(payloads):
        reference.send(data, 0.001 * i)
    expected = reference.deliver(np.inf)
    assert 0 < len(expected) < n  # the seed drops some, not all

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    # The sender blocks rather than drops when its queue is full, so that every packet
    # reaches the receiving channel even on a stalled machine.
    local, remote = open_pair(
        endpoint, "loss", impairments=cfg, rng=np.random.default_rng(2024), congestion="block"
    )
    with local, remote:
        for i, data in enumerate(payloads):
            local.send_bytes(data, 0.001 * i)
        got: list[bytes] = []
        deadline = time.monotonic() + 3.0
        while remote.stats_in.sent_packets < n and time.monotonic() < deadline:
            got.extend(remote.receive_bytes(time.monotonic()))
            time.sleep(0.001)
        got.extend(remote.receive_bytes(time.monotonic()))
        assert remote.stats_in.sent_packets == n  # every packet reached the receiving channel
        assert got == expected
        st, ref = remote.stats_in, reference.stats
        assert (st.lost_random, st.lost_burst) == (ref.lost_random, ref.lost_burst)


def test_endpoints_that_cannot_be_opened_give_one_line_link_errors() -> None:
    port = free_port()
    with pytest.raises(LinkError, match=rf"cannot connect to tcp/127.0.0.1:{port}: Unable to connect") as e:
        ZenohPipe(f"tcp/127.0.0.1:{port}", mode="connect", side="local", connect_timeout=0.3)
    assert "\n" not in str(e.value) and ".rs:" not in str(e.value)
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        busy = taken.getsockname()[1]
        with pytest.raises(LinkError, match=rf"cannot listen on tcp/127.0.0.1:{busy}: .*in use"):
            ZenohPipe(f"tcp/127.0.0.1:{busy}", mode="listen", side="remote")
    with pytest.raises(LinkError, match=r"cannot listen on tcp/192\.0\.2\.1:7447"):  # not this host's address
        ZenohPipe("tcp/192.0.2.1:7447", mode="listen", side="remote")


def test_close_is_clean_and_idempotent() -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with ZenohPipe(endpoint, mode="listen", side="remote", session="close") as pipe:
        assert not pipe.closed
        assert "open" in repr(pipe)
        with pytest.raises(LinkError, match="no subscriber of lagless/close/backward"):
            pipe.wait_for_peer(0.1)
    assert pipe.closed and "closed" in repr(pipe)
    pipe.close()
    pipe.close()
    with pytest.raises(LinkError, match=r"cannot send: the ZenohPipe on .* is closed"):
        pipe.send_bytes(b"x", 0.0)
    assert pipe.receive_bytes(1.0) == []
    # The port is free again.
    with ZenohPipe(endpoint, mode="listen", side="remote", session="close"):
        pass


def _certificates(folder: Path) -> tuple[Path, Path, Path]:
    """A throwaway certificate authority and a server certificate it signs for 127.0.0.1 and
    localhost: (the authority's certificate, the server's certificate, its private key), PEM."""
    import datetime
    import ipaddress

    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    now = datetime.datetime.now(datetime.UTC)
    valid = (now - datetime.timedelta(minutes=5), now + datetime.timedelta(days=1))

    def certificate(subject: str, key: Any, issuer: str, signer: Any, ca: bool) -> x509.Certificate:
        builder = (
            x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, subject)]))
            .issuer_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, issuer)]))
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(valid[0])
            .not_valid_after(valid[1])
            .add_extension(x509.BasicConstraints(ca=ca, path_length=None), critical=True)
        )
        if not ca:
            names = [x509.DNSName("localhost"), x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]
            builder = builder.add_extension(x509.SubjectAlternativeName(names), critical=False)
        return builder.sign(signer, hashes.SHA256())

    ca_key, server_key = ec.generate_private_key(ec.SECP256R1()), ec.generate_private_key(ec.SECP256R1())
    ca = certificate("lagless test CA", ca_key, "lagless test CA", ca_key, True)
    server = certificate("localhost", server_key, "lagless test CA", ca_key, False)
    paths = folder / "ca.pem", folder / "server.pem", folder / "server.key"
    paths[0].write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    paths[1].write_bytes(server.public_bytes(serialization.Encoding.PEM))
    paths[2].write_bytes(
        server_key.private_bytes(
            serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
        )
    )
    return paths


def test_tls_round_trip_with_generated_certificates(tmp_path: Path) -> None:
    """A ``tls/`` endpoint end to end: the listener presents a certificate signed by an
    authority made here, the connector trusts that authority; bytes go both ways."""
    ca, cert, key = _certificates(tmp_path)
    endpoint = f"tls/localhost:{free_port()}"
    remote = ZenohPipe(
        endpoint,
        mode="listen",
        side="remote",
        session="tls",
        tls=TlsConfig(certificate=cert, private_key=key),
    )
    with remote:
        local = ZenohPipe(
            endpoint,
            mode="connect",
            side="local",
            session="tls",
            tls=TlsConfig(root_ca=ca),
            connect_timeout=5.0,
        )
        with local:
            local.wait_for_peer(5.0)
            remote.wait_for_peer(5.0)
            local.send_bytes(b"over tls", 0.0)
            remote.send_bytes(b"and back", 0.0)
            assert collect(remote.receive_bytes, 1, timeout=5.0) == [b"over tls"]
            assert collect(local.receive_bytes, 1, timeout=5.0) == [b"and back"]


def test_tls_refuses_a_listener_signed_by_an_authority_not_trusted(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    _, cert, key = _certificates(tmp_path / "a")
    stranger_ca, _, _ = _certificates(tmp_path / "b")
    endpoint = f"tls/localhost:{free_port()}"
    listener = TlsConfig(certificate=cert, private_key=key)
    with ZenohPipe(endpoint, mode="listen", side="remote", session="tls", tls=listener) as remote:
        # a connector that trusts another authority is refused, in one line
        with pytest.raises(LinkError, match=rf"cannot connect to {endpoint}") as refused:
            ZenohPipe(
                endpoint,
                mode="connect",
                side="local",
                session="tls",
                tls=TlsConfig(root_ca=stranger_ca),
                connect_timeout=1.0,
            )
        assert "\n" not in str(refused.value)
        with pytest.raises(LinkError):
            remote.wait_for_peer(0.2)  # nobody got through

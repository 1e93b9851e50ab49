"""What a live side is told to do: :class:`ServeOptions`, checked before anything opens.

The scenario's parameters are set as for a simulated run (``--delay``, ``--loss``,
``--duration`` and ``--set NAME=VALUE``); the live run's own parameters, the safety layer
of the remote side, are set with ``--set safety.NAME=VALUE`` (for example
``--set safety.watchdog.timeout=0.5``; see :class:`~lagless.safety.SafetyParams`), and the
local side's fade on a lost link with ``--set link_loss.NAME=VALUE``
(:class:`~lagless.local.LinkLossParams`), and where the robot side's perception runs with
``--set robot_site.perception=process|loop`` (:class:`RobotSiteParams`).

Both sides must agree on everything in :meth:`ServeOptions.agreed`: the scenario's config,
whether packets are authenticated, and the seed. The handshake compares its digest and
names the parameters that differ.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lagless.config import apply_overrides, as_dict, group, param
from lagless.errors import ConfigError
from lagless.link import ChannelConfig, SecretBytes, load_key_file
from lagless.link.zenoh_pipe import TlsConfig, key_expr, parse_endpoint
from lagless.live.registry import get_servable
from lagless.local import LinkLossParams
from lagless.priority import PRIORITIES
from lagless.safety import SafetyParams

__all__ = ["SIDES", "LiveParams", "RobotSiteParams", "ServeOptions", "resolve_options"]

SIDES = ("remote", "local")
"""The sides a process can serve."""


@dataclass(frozen=True)
class RobotSiteParams:
    """How the robot side runs its work (``--set robot_site.NAME=VALUE``)."""

    perception: str = param(
        "process",
        "-",
        "where the robot side's perception runs: process (its own, off the control loop) or "
        "loop (in the control loop's ticks, as the simulated run; the baseline)",
        choices=("process", "loop"),
    )


@dataclass(frozen=True)
class LiveParams:
    """The live run's own parameters (``--set safety.NAME=VALUE``, ``--set link_loss.NAME=VALUE``,
    ``--set robot_site.NAME=VALUE``): the remote side's safety layer, the local side's reaction
    to a silent robot side, where the robot side's perception runs."""

    safety: SafetyParams = group(SafetyParams)
    link_loss: LinkLossParams = group(LinkLossParams)
    robot_site: RobotSiteParams = group(RobotSiteParams)


@dataclass(frozen=True)
class ServeOptions:
    """One side of a live run, resolved.

    side: "remote" (world and robot site) or "local" (operator's site)
    scenario: a servable scenario's name
    endpoint: ``PROTOCOL/HOST:PORT`` (see :mod:`lagless.link.zenoh_pipe`)
    mode: "listen" on the endpoint or "connect" to it
    config: the scenario's config
    live: the live run's own parameters (the remote side's safety layer)
    seed: the seed of every random draw
    session: the session name (two runs with different names never hear each other)
    psk: the pre-shared key (None: packets are not authenticated)
    out: where to write metrics.json, run.mcap and the figures (None: nowhere)
    status_interval: seconds of loop time between two status lines [s]
    impairments: the receiving end's emulated channel in place of the one the config gives
        (None: the config's)
    connect_timeout: how long a connecting side tries to reach the listener [s]
    peer_timeout: how long to wait for the peer once the transport is open [s]: for its
        subscriber, and on the robot side also for an operator who opens a session (None: as
        long as it takes, for a listener; 10 s for a connecting side)
    tls: the PEM files of a ``tls/`` endpoint (Zenoh's own TLS; None: none)
    priority: "realtime" (the loop thread at a real-time policy where the system allows it,
        :mod:`lagless.priority`) or "normal"
    console_port: the operator's side serves the console's page on this port, with a person
        in the simulated operator's place (:mod:`lagless.console.live`; None: no console)
    """

    side: str
    scenario: str
    endpoint: str
    mode: str
    config: Any
    live: LiveParams = field(default_factory=LiveParams)
    seed: int = 0
    session: str = "default"
    psk: SecretBytes | None = None
    out: Path | None = None
    status_interval: float = 1.0
    impairments: ChannelConfig | None = None
    connect_timeout: float = 10.0
    peer_timeout: float | None = None
    tls: TlsConfig | None = None
    priority: str = "realtime"
    console_port: int | None = None

    def agreed(self) -> dict[str, Any]:
        """What both sides must agree on, as the handshake compares it."""
        return {**as_dict(self.config), "live": {"authenticated": self.psk is not None, "seed": self.seed}}


def resolve_options(
    *,
    side: str,
    scenario: str,
    listen: str | None,
    connect: str | None,
    settings: Sequence[str] = (),
    delay: float | None = None,
    loss: float | None = None,
    duration: float | None = None,
    key_file: str | Path | None = None,
    insecure: bool = False,
    seed: int = 0,
    session: str = "default",
    out: Path | None = None,
    tls_root_ca: Path | None = None,
    tls_certificate: Path | None = None,
    tls_key: Path | None = None,
    priority: str = "realtime",
    wait: float | None = None,
    console_port: int | None = None,
) -> ServeOptions:
    """:class:`ServeOptions` from command-line values; a bad one is a one-line
    :class:`~lagless.errors.ConfigError`. The key file is read here (and never shown)."""
    from lagless.scenarios import get_scenario

    if side not in SIDES:
        raise ConfigError(f"side must be one of {', '.join(SIDES)}, got {side!r}")
    get_servable(scenario)
    if priority not in PRIORITIES:
        raise ConfigError(f"priority must be one of {', '.join(PRIORITIES)}, got {priority!r}")
    if (listen is None) == (connect is None):
        raise ConfigError("give exactly one of --listen ENDPOINT and --connect ENDPOINT")
    if console_port is not None and side != "local":
        raise ConfigError("--console is for the operator's side: lagless serve local ... --console")
    endpoint = str(parse_endpoint(listen if listen is not None else connect))  # type: ignore[arg-type]
    key_expr(session, "forward")  # checks the name
    if key_file is not None and insecure:
        raise ConfigError("give either --key-file or --insecure, not both")
    if key_file is None and not insecure:
        raise ConfigError(
            "no --key-file: refusing to run with unauthenticated packets; give --key-file FILE "
            "(a pre-shared key of at least 32 bytes, the same on both sides) or --insecure"
        )
    psk = load_key_file(key_file) if key_file is not None else None
    tls = None
    if any(v is not None for v in (tls_root_ca, tls_certificate, tls_key)):
        if not endpoint.startswith("tls/"):
            raise ConfigError(f"--tls-* files need a tls/HOST:PORT endpoint, got {endpoint}")
        tls = TlsConfig(root_ca=tls_root_ca, certificate=tls_certificate, private_key=tls_key)
    elif endpoint.startswith("tls/"):
        raise ConfigError(
            "a tls/ endpoint needs --tls-root-ca (to connect) or --tls-cert and --tls-key (to listen)"
        )
    own = ("safety.", "link_loss.", "robot_site.")
    ours = [s for s in settings if s.partition("=")[0].strip().startswith(own)]
    theirs = [s for s in settings if s not in ours]
    for name, value in (("delay", delay), ("loss", loss), ("duration", duration)):
        if value is not None:
            theirs.append(f"{name}={value}")
    config = apply_overrides(get_scenario(scenario).default_config(), theirs)
    live = apply_overrides(LiveParams(), ours)
    return ServeOptions(
        side=side,
        scenario=scenario,
        endpoint=endpoint,
        mode="listen" if listen is not None else "connect",
        config=config,
        live=live,
        seed=seed,
        session=session,
        psk=psk,
        out=out,
        tls=tls,
        priority=priority,
        peer_timeout=wait,
        console_port=console_port,
    )

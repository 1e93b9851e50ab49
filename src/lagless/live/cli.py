"""The ``lagless serve`` command: one side of a live run, in this process.

::

    lagless serve remote SCENARIO --listen ENDPOINT  [options]   # the robot's machine
    lagless serve local  SCENARIO --connect ENDPOINT [options]   # the operator's machine

Either side may listen and the other connect; the usual way is that the remote side
listens. Options, the same on both sides (the handshake refuses a session whose settings
differ, on both sides, naming the difference):

* ``--delay S``: emulated round-trip delay [s], half applied at each receiving end;
* ``--loss P``: emulated loss probability per direction;
* ``--duration S``: how long the loop runs [s];
* ``--seed N``: the seed of every random draw (the emulated channels draw what the
  simulated link of ``lagless run`` draws for the same seed);
* ``--set NAME=VALUE``: a scenario parameter, or the safety layer's
  (``--set safety.watchdog.timeout=0.5``);
* ``--key-file FILE``: the pre-shared key (at least 32 bytes, for example 64 hex digits made
  by ``python -c "import secrets; print(secrets.token_hex(32))"``), the same file on both
  machines; without it the command refuses to start unless ``--insecure`` is given;
* ``--session NAME``: the session name; runs with different names never hear each other;
* ``--priority realtime|normal``: the loop thread's scheduling (default realtime: Linux's
  ``SCHED_FIFO`` where this process may use it, else normal; :mod:`lagless.priority`);
* ``--out DIR``: write this side's ``metrics.json``, ``run.mcap`` and figures there (two
  sides on one machine need two folders);
* ``--console [--console-port P]`` (the operator's side only): a person drives the side from
  the console's page on ``http://127.0.0.1:P`` (default 8080) in place of the simulated
  operator (:mod:`lagless.console.live`).

Ctrl-C or SIGTERM stops a side cleanly (exit status 0); a bad option or a mismatch with
the peer ends it with one line and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from lagless.priority import PRIORITIES

__all__ = ["add_serve_parser", "serve_command"]


def _probability(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a probability, got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {text!r}")
    return value


def add_serve_parser(
    sub: Any, *, seconds: Callable[[str], float], seed: Callable[[str], int], port: Callable[[str], int]
) -> None:
    """Add ``serve`` to the subcommands ``sub``; ``seconds``, ``seed`` and ``port`` parse those
    values."""
    s = sub.add_parser("serve", help="serve one side of a live run over the network (Zenoh)")
    s.add_argument("side", choices=("remote", "local"), help="remote: world and robot site; local: operator")
    from lagless.live.registry import servable

    s.add_argument("scenario", help=f"the scenario (servable: {', '.join(servable())})")
    where = s.add_mutually_exclusive_group(required=True)
    where.add_argument("--listen", metavar="ENDPOINT", help="listen on PROTOCOL/HOST:PORT (tcp/0.0.0.0:7447)")
    where.add_argument("--connect", metavar="ENDPOINT", help="connect to PROTOCOL/HOST:PORT")
    s.add_argument("--delay", type=seconds, help="emulated round-trip delay [s], half per direction")
    s.add_argument("--loss", type=_probability, help="emulated loss probability per direction")
    s.add_argument("--duration", type=seconds, help="loop duration [s]")
    s.add_argument("--seed", type=seed, default=0, help="seed of every random draw (default 0)")
    s.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="set a parameter")
    s.add_argument("--key-file", type=Path, help="pre-shared key file (at least 32 bytes)")
    s.add_argument("--insecure", action="store_true", help="run without packet authentication")
    s.add_argument("--session", default="default", help="session name (default: default)")
    s.add_argument("--out", type=Path, help="write this side's metrics.json, run.mcap and figures here")
    s.add_argument(
        "--wait",
        type=seconds,
        metavar="SECONDS",
        help="how long to wait for the peer (the robot side: for an operator who opens a session); "
        "default: a listener as long as it takes, a connecting side 10 s",
    )
    s.add_argument(
        "--priority",
        choices=PRIORITIES,
        default="realtime",
        help="the loop thread's scheduling: realtime where allowed (default), or normal",
    )
    s.add_argument(
        "--console",
        action="store_true",
        help="the operator's side: drive it yourself from the console's page (see --console-port)",
    )
    s.add_argument(
        "--console-port", type=port, default=8080, help="the console page's port on 127.0.0.1 (default 8080)"
    )
    s.add_argument("--tls-root-ca", type=Path, help="tls/ endpoint: the authority's certificate (PEM)")
    s.add_argument("--tls-cert", type=Path, help="tls/ endpoint: this side's certificate (PEM)")
    s.add_argument("--tls-key", type=Path, help="tls/ endpoint: this side's private key (PEM)")


def serve_command(args: argparse.Namespace) -> None:
    """Run ``lagless serve`` with the parsed ``args``."""
    from lagless.live.options import resolve_options
    from lagless.live.serve import serve

    options = resolve_options(
        side=args.side,
        scenario=args.scenario,
        listen=args.listen,
        connect=args.connect,
        settings=args.set,
        delay=args.delay,
        loss=args.loss,
        duration=args.duration,
        key_file=args.key_file,
        insecure=args.insecure,
        seed=args.seed,
        session=args.session,
        out=args.out,
        tls_root_ca=args.tls_root_ca,
        tls_certificate=args.tls_cert,
        tls_key=args.tls_key,
        priority=args.priority,
        wait=args.wait,
        console_port=args.console_port if args.console else None,
    )
    if options.psk is None:
        print(
            f"lagless serve {options.side}: warning: --insecure: packets are not authenticated",
            file=sys.stderr,
        )
    serve(options)

"""Live runs: a scenario's two halves in two processes, over Zenoh, at wall-clock pace.

A live run is a simulated run with the link replaced by a network: each side runs in its
own process (or on its own machine) with the same side code, and they share nothing but
the encoded packets. Two machines, the robot's and the operator's::

    # a pre-shared key, copied to both machines (keep it secret; it is never printed)
    python -c "import secrets; print(secrets.token_hex(32))" > psk.key

    # robot machine: the world and the robot site, listening
    lagless serve remote direct --listen tcp/0.0.0.0:7447 --key-file psk.key --out runs/remote

    # operator machine: the operator's site, connecting
    lagless serve local direct --connect tcp/ROBOT-HOST:7447 --key-file psk.key --out runs/local

Endpoints are ``tcp/HOST:PORT``, ``udp/HOST:PORT`` or ``tls/HOST:PORT``
(:mod:`lagless.link.zenoh_pipe`); nothing is discovered, each side reaches only the endpoint
it is given. On one machine use ``127.0.0.1``. Both sides take the same settings
(``--delay``, ``--loss``, ``--duration``, ``--seed``, ``--set``); ``--delay`` emulates a
round-trip delay on top of the network's, half at each receiving end.

What happens, in order (each module's notes give the details):

* :mod:`~lagless.live.session`: the handshake (versions, scenario and config digest,
  device capabilities, clock offset), the session keys, and
  :mod:`~lagless.live.start`, the agreed instant of tick 0, which also confirms the keys;
* :mod:`~lagless.live.remote_process` and :mod:`~lagless.live.local_process`: each side's
  half as the scenario builds it (:mod:`~lagless.live.registry`), the remote side wrapped in
  the safety layer, the local side sending heartbeats;
* :mod:`~lagless.live.loop_link`: the loop's packets on loop time, sealed, through the
  receiving end's emulated impairments;
* :mod:`~lagless.live.pacing` and :mod:`~lagless.live.status`: the 1 kHz loop at wall-clock
  pace, and a status line each second;
* :mod:`~lagless.live.serve`: the whole of one side, and its outputs (the loop thread at
  real-time priority where allowed, :mod:`lagless.priority`);
  :mod:`~lagless.live.loopback`: both sides in one process over loopback, for tests;
* :mod:`~lagless.live.merge`: afterwards, both sides' outputs as one run.

Only scenarios declared in :mod:`~lagless.live.registry` can be served (now: ``direct``
and ``xu_exploration``).
"""

__all__: list[str] = []

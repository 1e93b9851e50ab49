"""Real-time scheduling for the thread of a live loop (:mod:`lagless.live`), where the
operating system allows it.

A live side's loop thread asks Linux for the ``SCHED_FIFO`` policy while its loop runs
(:func:`loop_priority`), at :data:`LOOP_PRIORITY` for its side: the haptic (local) loop
above the remote one, both above every ordinary thread, so that neither the other side's
process nor background work (decoding, KD-tree rebuilds, Zenoh's own threads) takes the
core the loop is about to need. Only the calling thread changes: the threads a side starts
before its loop keep the ordinary policy, and background work runs in threads made by
:func:`background_thread`, which drop to the ordinary policy first, so that none inherits
the loop's whichever thread starts it.

Measured on a 2-core machine with both sides of ``direct`` running (``lagless bench
--live``, 60 s each, the same hour): the local loop missed 0.32 % of its deadlines at this
policy and 4.9 % at the ordinary one, its p99 lateness 0.15 ms against 4.9 ms; an empty
loop alone missed 0.27 % (the machine's floor).

The policy needs the right to raise it (root, ``CAP_SYS_NICE``, or an ``rtprio`` limit in
``/etc/security/limits.conf``); without it, or off Linux, the loop runs at the ordinary
policy and :func:`loop_priority` says so. ``--priority normal`` asks for nothing.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from lagless.errors import ConfigError

__all__ = ["LOOP_PRIORITY", "PRIORITIES", "background_thread", "loop_priority", "ordinary_priority"]

PRIORITIES = ("realtime", "normal")
"""What ``--priority`` may ask for."""
LOOP_PRIORITY = {"local": 20, "remote": 10}
"""The ``SCHED_FIFO`` priority of each side's loop thread (1-99; higher runs first)."""


@contextmanager
def loop_priority(wanted: str, side: str) -> Iterator[str]:
    """Run the body with the calling thread at ``SCHED_FIFO`` :data:`LOOP_PRIORITY` [side] if
    ``wanted`` is "realtime" and the system allows it; yields what the thread got ("SCHED_FIFO
    20", or "normal" with the reason), and restores the thread's policy after."""
    if wanted not in PRIORITIES:
        raise ConfigError(f"priority must be one of {', '.join(PRIORITIES)}, got {wanted!r}")
    if wanted == "normal":
        yield "normal (as asked)"
        return
    if not hasattr(os, "sched_setscheduler"):
        yield "normal (this system has no real-time scheduling)"
        return
    priority = LOOP_PRIORITY[side]
    refused: str | None = None
    try:
        before = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as e:
        refused = f"normal (real-time refused: {e.strerror}; it needs CAP_SYS_NICE or an rtprio limit)"
    if refused is not None:
        yield refused
        return
    try:
        yield f"SCHED_FIFO {priority}"
    finally:
        os.sched_setscheduler(0, before[0], before[1])


def ordinary_priority() -> None:
    """Put the calling thread at the ordinary policy (a background thread's first call, in
    case the thread that started it runs at a real-time one). Lowering is allowed to every
    process; where a sandbox forbids the call altogether, the thread stays as it is."""
    if hasattr(os, "sched_setscheduler"):
        try:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass  # no scheduling calls here: nothing was raised either


def background_thread(target: Callable[[], None], name: str) -> threading.Thread:
    """A daemon thread (not started) that runs ``target`` at the ordinary policy, whatever
    the policy of the thread that starts it."""

    def run() -> None:
        ordinary_priority()
        target()

    return threading.Thread(target=run, name=name, daemon=True)

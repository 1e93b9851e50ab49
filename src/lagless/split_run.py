"""A simulated run's two sites in two processes, the link's delay as their lookahead.

The operator's site and the robot site share nothing but the link's packets, and a packet
sent at tick k arrives no earlier than k + D, D the link's least one-way delay in ticks
(conservative parallel discrete-event simulation, with the delay as the lookahead). So the
sites need not run in lock step. Both run in windows of one stop period (``stop_every``
ticks) and report after each: the robot site sends the packets it sent and whether the run
stopped, the operator's site the packets it sent. Before a window [s, s + W):

- the robot site waits until the operator's site has done s + W - D_forward ticks (every
  packet arriving in the window has then been sent and handed over);
- the operator's site waits until the robot site has done s ticks: the stop rule's verdict
  at s, and (with D_backward >= W) every packet arriving in the window.

So the robot site may run up to about D / W windows ahead, the operator's site none; each
has a core of its own. Every packet still reaches its receiver before the tick it arrives
at, in the same order, and the stop rule is polled on the same ticks as in one process, so
a split run gives exactly the results of one process (a test checks it).

The robot site runs in a child process forked from the caller (POSIX ``fork``: it
inherits the built sites, nothing is pickled but the packets in flight and the results);
the operator's site runs in the caller. :func:`split_window` says whether a run can be
split: not without ``fork``, nor where a direction's delay is shorter than one stop period
or not bounded below (jitter, a delay profile).
"""

from __future__ import annotations

import gc
import multiprocessing
import os
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from lagless.clock import TICK, RunTiming, Scheduler
from lagless.errors import LaglessError
from lagless.link.channel import Channel
from lagless.link.simulated import SimulatedLink
from lagless.link.stats import ChannelStats

__all__ = ["SplitRunError", "run_split", "split_window"]


class SplitRunError(LaglessError, RuntimeError):
    """The robot site's process failed; the message carries its error."""


def _delay_ticks(channel: Channel) -> int:
    """The least one-way delay of ``channel`` in whole ticks."""
    return int(channel.least_delay() / TICK + 1e-6)


def split_window(link: SimulatedLink, stop_every: int = 100) -> int:
    """The window [ticks] a run over ``link`` can be split with (``stop_every``), 0 where it
    cannot: without ``fork``, or where a direction's least delay is under one window."""
    if "fork" not in multiprocessing.get_all_start_methods():
        return 0
    least = min(_delay_ticks(link.forward), _delay_ticks(link.backward))
    return stop_every if least >= stop_every else 0


@dataclass
class _Report:
    """What a site sends after each window: the packets it sent, its ticks done, and (the
    robot site) whether the run is over."""

    entries: list[Any]
    done: int
    over: bool = False


def run_split(
    local: Scheduler,
    remote: Scheduler,
    link: SimulatedLink,
    n_ticks: int,
    window: int,
    *,
    remote_result: Callable[[], Any],
    remote_stop: Callable[[], bool] | None = None,
    on_progress: Callable[[int], None] | None = None,
    profile: bool = False,
) -> tuple[RunTiming, Any]:
    """Run ``local`` in this process and ``remote`` in a forked one, for at most ``n_ticks``.

    link: the link between them (``local`` sends on its forward channel); window: from
    :func:`split_window` (> 0), also the period the stop rule is polled at;
    remote_result: called in the child once the run is over, its (picklable) value is
    returned here; remote_stop: the stop rule, polled on the robot site; on_progress:
    called here with the ticks done.

    Returns the run's timing (the wall time of the whole split run; with ``profile``, every
    component's per-call costs from both processes) and ``remote_result()``'s value. On
    return, ``link``'s statistics are both directions' as one process would have them.
    """
    lead = min(_delay_ticks(link.forward), _delay_ticks(link.backward))
    if window <= 0 or lead < window:
        raise ValueError(f"window must be in (0, {lead}] ticks (the least one-way delay), got {window}")
    parent, child = multiprocessing.get_context("fork").Pipe()
    wall0 = time.perf_counter()
    # Objects alive now are left out of garbage collections (in both processes) while the
    # run lasts: a collection would touch every one of them, and each first write to a page
    # shared since the fork costs a page copy.
    gc.freeze()
    pid = os.fork()
    if pid == 0:  # the robot site
        parent.close()
        _robot_site(child, remote, link, n_ticks, window, remote_result, remote_stop, profile)
    child.close()
    try:
        timing, result = _operator_site(parent, local, link, n_ticks, window, on_progress, profile)
    finally:
        parent.close()
        os.waitpid(pid, 0)
        gc.unfreeze()
    wall = time.perf_counter() - wall0
    return timing._replace(wall_time_s=wall), result


class _Costs:
    """The per-call costs of a site's components, gathered over its windows."""

    def __init__(self) -> None:
        self._parts: dict[str, list[np.ndarray]] = {}

    def add(self, timing: RunTiming) -> None:
        for name, cost in timing.component_cost_s.items():
            self._parts.setdefault(name, []).append(cost)

    def merged(self) -> dict[str, np.ndarray]:
        return {name: np.concatenate(parts) for name, parts in self._parts.items()}


def _operator_site(
    conn: Connection,
    local: Scheduler,
    link: SimulatedLink,
    n_ticks: int,
    window: int,
    on_progress: Callable[[int], None] | None,
    profile: bool,
) -> tuple[RunTiming, Any]:
    limit = n_ticks
    done = 0
    remote_done = 0
    costs = _Costs()

    def take(report: _Report) -> None:
        nonlocal remote_done, limit
        _put_in_flight(link.backward, report.entries)
        remote_done = report.done
        if report.over:
            limit = remote_done

    while True:
        while remote_done < limit and (remote_done < done or conn.poll()):
            take(_receive(conn))  # the robot site's verdict at ``done``, and its packets
        if done >= limit:
            break
        progress = None if on_progress is None else (lambda k, start=done: on_progress(start + k))
        timing = local.run(
            min(window, limit - done), on_progress=progress, progress_every=window, profile=profile
        )
        done += timing.ticks
        costs.add(timing)
        if remote_done < limit:  # (the robot site needs no more once it is over)
            try:
                conn.send(_Report(_take_in_flight(link.forward), done))
            except BrokenPipeError:  # it is over, or failed: what it sent before its end says which
                pass
    forward_received, backward_sent, remote_costs, result = _receive_final(conn)
    link.forward.stats = ChannelStats.combined(link.forward.stats, forward_received)
    link.backward.stats = ChannelStats.combined(backward_sent, link.backward.stats)
    merged = costs.merged()
    merged.update(remote_costs)
    return RunTiming(done, done * TICK, 0.0, None, merged), result


def _robot_site(
    conn: Connection,
    remote: Scheduler,
    link: SimulatedLink,
    n_ticks: int,
    window: int,
    remote_result: Callable[[], Any],
    remote_stop: Callable[[], bool] | None,
    profile: bool,
) -> None:
    """The child's whole life: windows until the run is over, the results, then exit."""
    status = 0
    try:
        stopped: list[bool] = []

        def stop() -> bool:
            if remote_stop is not None and remote_stop():
                stopped.append(True)
                return True
            return False

        lead = _delay_ticks(link.forward)
        done = 0
        local_done = 0
        costs = _Costs()
        while True:
            size = min(window, n_ticks - done)
            while local_done < done + size - lead or conn.poll():  # every packet due in the window
                report: _Report = conn.recv()
                _put_in_flight(link.forward, report.entries)
                local_done = report.done
            timing = remote.run(size, should_stop=stop, progress_every=window, profile=profile)
            done += timing.ticks
            costs.add(timing)
            over = bool(stopped) or done >= n_ticks
            conn.send(_Report(_take_in_flight(link.backward), done, over))
            if over:  # the results, while the operator's site catches up
                break
        conn.send(("ok", (link.forward.stats, link.backward.stats, costs.merged(), remote_result())))
    except BaseException:  # report it to the parent, whatever it is, then exit
        status = 1
        try:
            conn.send(("error", traceback.format_exc()))
        except (OSError, ValueError):
            pass
    finally:
        conn.close()
        os._exit(status)  # no atexit handlers, no flushing of the parent's buffers


def _receive(conn: Connection) -> _Report:
    message = _recv(conn)
    if isinstance(message, _Report):
        return message
    _raise(message)
    raise SplitRunError(f"the robot site sent {type(message).__name__}, not a report")


def _receive_final(conn: Connection) -> tuple[ChannelStats, ChannelStats, dict[str, np.ndarray], Any]:
    message = _recv(conn)
    if isinstance(message, tuple) and message[0] == "ok":
        final: tuple[ChannelStats, ChannelStats, dict[str, np.ndarray], Any] = message[1]
        return final
    _raise(message)
    raise SplitRunError("the robot site sent no results")


def _recv(conn: Connection) -> Any:
    try:
        return conn.recv()
    except EOFError:
        raise SplitRunError("the robot site's process ended without a word") from None


def _raise(message: Any) -> None:
    if isinstance(message, tuple) and message[0] == "error":
        last = str(message[1]).strip().splitlines()[-1]
        raise SplitRunError(f"the robot site failed: {last}\n{message[1]}")


def _take_in_flight(channel: Channel) -> list[Any]:
    """The packets ``channel`` holds in flight, taken out of it (the sender's copy)."""
    entries = channel.in_flight()
    channel.clear_in_flight()
    return entries


def _put_in_flight(channel: Channel, entries: list[Any]) -> None:
    """Hand the sender's packets in flight to the receiver's copy of ``channel``."""
    for entry in entries:
        channel.put_in_flight(entry)

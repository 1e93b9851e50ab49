"""A simulated run's two sites in two processes, the link's delay as their lookahead.

The operator's site and the robot site share nothing but the link's packets, and a packet
sent at tick k arrives no earlier than k + D, D the link's least one-way delay in ticks. So
the sites need not run in lock step: with windows j of L_j ticks, L_j + L_(j+1) <= D, the
robot site runs window j + 1 while the operator's site runs window j, and they swap the
packets in flight between windows (conservative parallel discrete-event simulation, with the delay as the
lookahead). Every packet still reaches its receiver before the tick it arrives at, in the
same order, so a split run gives exactly the sequential run's results (a test checks it)
while each site has a core of its own.

The robot site runs in a child process forked from the caller (POSIX ``fork``: it
inherits the built sites, nothing is pickled but the packets in flight and the results);
the operator's site runs in the caller. The child evaluates the run's stop rule (on the
robot site's state, every ``stop_every`` ticks as :meth:`Scheduler.run` does), so both
sites end on the same tick. The first window is one stop period (the operator's site
waits for it), the others L = :func:`split_window`. :func:`split_window` says whether a run can be split: not
without ``fork``, nor where the delay is shorter than two stop periods or not bounded
below (jitter, a delay profile).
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


def split_window(link: SimulatedLink, stop_every: int = 100) -> int:
    """The window [ticks] a run over ``link`` can be split with, 0 where it cannot.

    The largest multiple of ``stop_every`` ticks that is at most half the least one-way
    delay of either direction (so the stop rule is polled on the same ticks as in one
    process). 0 without ``fork``, or where a direction's delay is not bounded below.
    """
    if "fork" not in multiprocessing.get_all_start_methods():
        return 0
    least = min(link.forward.least_delay(), link.backward.least_delay())
    half = int(least / TICK + 1e-6) // 2
    return (half // stop_every) * stop_every


@dataclass
class _Window:
    """What the robot site sends after each window: its packets sent, and whether it stopped."""

    entries: list[Any]
    ticks: int
    stopped: bool


def run_split(
    local: Scheduler,
    remote: Scheduler,
    link: SimulatedLink,
    n_ticks: int,
    window: int,
    *,
    remote_result: Callable[[], Any],
    remote_stop: Callable[[], bool] | None = None,
    stop_every: int = 100,
    on_progress: Callable[[int], None] | None = None,
    profile: bool = False,
) -> tuple[RunTiming, Any]:
    """Run ``local`` in this process and ``remote`` in a forked one, for at most ``n_ticks``.

    link: the link between them (``local`` sends on its forward channel); window: from
    :func:`split_window` (> 0); remote_result: called in the child once the run is over, its
    (picklable) value is returned here; remote_stop: the stop rule, polled on the robot
    site every ``stop_every`` ticks; on_progress: called here with the ticks done.

    Returns the run's timing (the wall time of the whole split run; with ``profile``, every
    component's per-call costs from both processes) and ``remote_result()``'s value. On
    return, ``link``'s statistics are both directions' as one process would have them.
    """
    if window <= 0 or window % stop_every:
        raise ValueError(f"window must be a positive multiple of {stop_every} ticks, got {window}")
    parent, child = multiprocessing.get_context("fork").Pipe()
    wall0 = time.perf_counter()
    # Objects alive now are left out of garbage collections (in both processes) while the
    # run lasts: a collection would touch every one of them, and each first write to a page
    # shared since the fork costs a page copy.
    gc.freeze()
    pid = os.fork()
    if pid == 0:  # the robot site
        parent.close()
        _robot_site(child, remote, link, n_ticks, window, remote_result, remote_stop, stop_every, profile)
    child.close()
    try:
        timing, result = _operator_site(
            parent, local, link, n_ticks, window, on_progress, stop_every, profile
        )
    finally:
        parent.close()
        os.waitpid(pid, 0)
        gc.unfreeze()
    wall = time.perf_counter() - wall0
    return timing._replace(wall_time_s=wall), result


def _operator_site(
    conn: Connection,
    local: Scheduler,
    link: SimulatedLink,
    n_ticks: int,
    window: int,
    on_progress: Callable[[int], None] | None,
    stop_every: int,
    profile: bool,
) -> tuple[RunTiming, Any]:
    limit = n_ticks
    done = 0
    remote_done = 0
    remote_over = False
    costs: dict[str, list[np.ndarray]] = {}
    while done < limit:
        size = stop_every if done == 0 else window  # the robot site's windows, one behind
        if not remote_over:  # the robot site's window j (it runs one ahead of this side)
            report = _receive(conn)
            _put_in_flight(link.backward, report.entries)
            remote_done += report.ticks
            if report.stopped or remote_done >= n_ticks:
                remote_over = True
                limit = remote_done
            else:  # what it needs for window j + 1: everything this side sent so far
                conn.send(_take_in_flight(link.forward))
        progress = None if on_progress is None else (lambda k, start=done: on_progress(start + k))
        timing = local.run(
            min(size, limit - done), on_progress=progress, progress_every=stop_every, profile=profile
        )
        done += timing.ticks
        for name, cost in timing.component_cost_s.items():
            costs.setdefault(name, []).append(cost)
    final = _receive_final(conn)  # sent by the robot site as soon as it was over
    forward_received, backward_sent, remote_costs, result = final
    link.forward.stats = ChannelStats.combined(link.forward.stats, forward_received)
    link.backward.stats = ChannelStats.combined(backward_sent, link.backward.stats)
    merged = {name: np.concatenate(parts) for name, parts in costs.items()}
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
    stop_every: int,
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

        done = 0
        costs: dict[str, list[np.ndarray]] = {}
        while True:
            size = stop_every if done == 0 else window
            timing = remote.run(
                min(size, n_ticks - done), should_stop=stop, progress_every=stop_every, profile=profile
            )
            done += timing.ticks
            for name, cost in timing.component_cost_s.items():
                costs.setdefault(name, []).append(cost)
            over = bool(stopped) or done >= n_ticks
            conn.send(_Window(_take_in_flight(link.backward), timing.ticks, over))
            if over:  # the results, while the operator's site runs its last window
                break
            _put_in_flight(link.forward, conn.recv())
        merged = {name: np.concatenate(parts) for name, parts in costs.items()}
        conn.send(("ok", (link.forward.stats, link.backward.stats, merged, remote_result())))
    except BaseException:  # report it to the parent, whatever it is, then exit
        status = 1
        try:
            conn.send(("error", traceback.format_exc()))
        except (OSError, ValueError):
            pass
    finally:
        conn.close()
        os._exit(status)  # no atexit handlers, no flushing of the parent's buffers


def _receive(conn: Connection) -> _Window:
    message = _recv(conn)
    if isinstance(message, _Window):
        return message
    _raise(message)
    raise SplitRunError(f"the robot site sent {type(message).__name__}, not a window")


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


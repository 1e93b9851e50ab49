"""The loop thread's scheduling (lagless.priority): asked, granted or refused, and restored."""

from __future__ import annotations

import os

import pytest

from lagless.errors import ConfigError
from lagless.live.options import resolve_options
from lagless.priority import LOOP_PRIORITY, background_thread, loop_priority, ordinary_priority

linux = pytest.mark.skipif(not hasattr(os, "sched_setscheduler"), reason="no POSIX scheduling here")


def _policy() -> tuple[int, int]:
    return os.sched_getscheduler(0), os.sched_getparam(0).sched_priority


def test_normal_asks_for_nothing() -> None:
    with loop_priority("normal", "local") as got:
        assert got.startswith("normal")


@linux
@pytest.mark.parametrize("side", ["local", "remote"])
def test_realtime_is_granted_or_refused_with_the_reason_and_always_restored(side: str) -> None:
    before = _policy()
    with loop_priority("realtime", side) as got:
        if got.startswith("SCHED_FIFO"):
            assert _policy() == (os.SCHED_FIFO, LOOP_PRIORITY[side])
            assert got == f"SCHED_FIFO {LOOP_PRIORITY[side]}"
        else:
            assert "refused" in got and _policy() == before
    assert _policy() == before


@linux
def test_the_local_loop_runs_before_the_remote_one() -> None:
    assert LOOP_PRIORITY["local"] > LOOP_PRIORITY["remote"] > 0


@linux
def test_a_background_thread_never_keeps_the_loop_policy() -> None:
    seen: list[tuple[int, int]] = []

    def work() -> None:
        seen.append(_policy())

    with loop_priority("realtime", "local"):
        worker = background_thread(work, "test")  # started from the loop thread
        worker.start()
        worker.join()
    assert seen == [(os.SCHED_OTHER, 0)]


def test_an_unknown_priority_is_refused() -> None:
    with pytest.raises(ConfigError, match="priority must be one of realtime, normal"):
        with loop_priority("high", "local"):
            pass
    with pytest.raises(ConfigError, match="priority must be one of"):
        resolve_options(
            side="local",
            scenario="direct",
            listen=None,
            connect="tcp/127.0.0.1:7447",
            insecure=True,
            priority="x",
        )


@linux
def test_a_refusal_is_said_and_the_loop_still_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*args: object) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    ran = False
    with loop_priority("realtime", "local") as got:
        ran = True
    assert ran and got.startswith("normal (real-time refused: Operation not permitted")
    ordinary_priority()  # a sandbox that forbids the call: the thread just stays as it is

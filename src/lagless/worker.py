"""A piece of a side's work in a process of its own: a robot's sensor node (a stereo matcher,
a ToF camera and its filters) that runs beside the simulation or the control loop.

:class:`NodeWorker` starts (or reuses) a worker process, builds a *node* there with
``factory(*args)`` and serves calls of it one at a time, in order: :meth:`NodeWorker.submit`
sends the arguments of a call, :meth:`NodeWorker.collect` returns the result of the oldest
call not yet collected (waiting for it if it is not done), and :meth:`NodeWorker.ready`
says, without waiting, whether that result has come (a control loop that must not wait
collects only then). The node is a picklable
module-level class; everything it is given and returns crosses the process boundary by
pickle, so the node shares nothing with its caller and a run stays reproducible: the same
calls in the same order give the same results as the node would here.

The process is a fresh Python running :func:`main` (so it never imports the caller's main
script) and talks over its standard input and output, one pickled message per length-
prefixed frame. A worker's process goes back to a pool when the worker is closed, and the
next worker takes it, so a Python session starts it once.
"""

from __future__ import annotations

import atexit
import os
import pickle
import select
import struct
import subprocess
import sys
import threading
from collections.abc import Callable
from typing import IO, Any

from lagless.errors import LaglessError

__all__ = ["NodeWorker", "main"]

_LENGTH = struct.Struct("<Q")
_STOP_TIMEOUT_S = 5.0


def _write(stream: IO[bytes], message: object) -> None:
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_LENGTH.pack(len(data)))
    stream.write(data)
    stream.flush()


def _read_exactly(stream: IO[bytes], n: int) -> bytes:
    chunks: list[bytes] = []
    while n > 0:
        chunk = stream.read(n)
        if not chunk:
            raise EOFError("the other side closed the pipe")
        chunks.append(chunk)
        n -= len(chunk)
    return b"".join(chunks)


def _read(stream: IO[bytes]) -> Any:
    (n,) = _LENGTH.unpack(_read_exactly(stream, _LENGTH.size))
    return pickle.loads(_read_exactly(stream, n))


# --- the worker process -------------------------------------------------------------------
def _serve(requests: IO[bytes], replies: IO[bytes]) -> int:
    """Answer requests until told to stop or the pipe closes: ``("setup", (factory, args))``
    builds a new node, ``("call", args)`` calls it, ``("stop",)`` ends."""
    node: Callable[..., Any] | None = None
    while True:
        try:
            request = _read(requests)
        except EOFError:
            return 0
        kind = request[0]
        if kind == "stop":
            return 0
        try:
            if kind == "setup":
                factory, args = request[1]
                node = factory(*args)
                _write(replies, ("ready", None))
            elif kind == "call" and node is not None:
                _write(replies, ("result", node(*request[1])))
            else:
                _write(replies, ("error", f"unexpected request {kind!r}"))
        except Exception as exc:  # reported to the caller, which raises it
            _write(replies, ("error", f"{type(exc).__name__}: {exc}"))


def main() -> int:
    """The worker process's entry point: the protocol runs on stdin and stdout; anything
    else written to stdout (by Python or by C code) goes to stderr."""
    replies = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    return _serve(sys.stdin.buffer, replies)


# --- the caller's end ---------------------------------------------------------------------
class _Process:
    """A running worker process and its pipes."""

    def __init__(self) -> None:
        try:
            self.popen = subprocess.Popen(
                [sys.executable, "-c", f"import sys, {__name__} as w; sys.exit(w.main())"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
            )
        except OSError as exc:
            raise LaglessError(f"cannot start a worker process: {exc}") from None
        assert self.popen.stdin is not None and self.popen.stdout is not None
        self.requests: IO[bytes] = self.popen.stdin
        # Unbuffered, so that nothing is read ahead of a reply and select() tells the truth.
        self.replies: IO[bytes] = os.fdopen(self.popen.stdout.fileno(), "rb", buffering=0, closefd=False)

    def alive(self) -> bool:
        return self.popen.poll() is None

    def stop(self) -> None:
        try:
            _write(self.requests, ("stop",))
            self.requests.close()
        except (OSError, ValueError):
            pass
        try:
            self.popen.wait(_STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            self.popen.wait()
        self.replies.close()
        assert self.popen.stdout is not None
        self.popen.stdout.close()


_idle: list[_Process] = []
_idle_lock = threading.Lock()


def _acquire() -> _Process:
    with _idle_lock:
        while _idle:
            process = _idle.pop()
            if process.alive():
                return process
    return _Process()


def _release(process: _Process) -> None:
    with _idle_lock:
        _idle.append(process)


@atexit.register
def _stop_idle() -> None:
    with _idle_lock:
        while _idle:
            _idle.pop().stop()


class NodeWorker:
    """The node ``factory(*args)`` in a worker process (see the module docstring).

    name: what the node is, for error messages (for example "vision")

    A failure of the process or of a call raises :class:`~lagless.errors.LaglessError`; the
    process is then stopped (its state is unknown). :meth:`close` when done.
    """

    def __init__(self, name: str, factory: Callable[..., Callable[..., Any]], *args: object) -> None:
        self.name = name
        self._process: _Process | None = _acquire()
        self._unread = 1  # replies not read yet, the set-up's included
        self._pending = 0
        self._send(("setup", (factory, args)))

    @property
    def pending(self) -> int:
        """Calls submitted and not yet collected."""
        return self._pending

    def submit(self, *args: object) -> None:
        """Call the node with ``args`` (in the worker, after the calls submitted before)."""
        self._send(("call", args))
        self._unread += 1
        self._pending += 1

    def ready(self) -> bool:
        """Whether the oldest pending call's result has begun to arrive: :meth:`collect` then
        waits only for the rest of that one message. Never waits itself."""
        if self._pending == 0 or self._process is None:
            return False
        replies = self._process.replies
        while select.select([replies], [], [], 0)[0]:
            if self._unread == self._pending:
                return True
            self._reply("ready")  # the set-up's reply comes first
        return False

    def collect(self) -> Any:
        """The result of the oldest call not yet collected (waits for it)."""
        if self._pending == 0:
            raise LaglessError(f"no {self.name} call is pending")
        while self._unread > self._pending:  # the set-up's reply comes first
            self._reply("ready")
        self._pending -= 1
        return self._reply("result")

    def close(self) -> None:
        """Read what is still coming and hand the process back to the pool (idempotent)."""
        process, self._process = self._process, None
        if process is None:
            return
        try:
            while self._unread:
                self._unread -= 1
                _read(process.replies)
        except (EOFError, OSError, ValueError, pickle.UnpicklingError):  # ValueError: a closed pipe
            process.stop()
            return
        self._pending = 0
        _release(process)

    def __del__(self) -> None:
        if getattr(self, "_process", None) is not None:
            self.close()

    def _send(self, message: object) -> None:
        if self._process is None:
            raise LaglessError(f"the {self.name} worker is closed")
        try:
            _write(self._process.requests, message)
        except (OSError, ValueError) as exc:
            self._fail(f"the {self.name} process is gone ({exc})")

    def _reply(self, kind: str) -> Any:
        if self._process is None:
            raise LaglessError(f"the {self.name} worker is closed")
        try:
            got, value = _read(self._process.replies)
        except (EOFError, OSError, pickle.UnpicklingError) as exc:
            self._fail(f"the {self.name} process ended unexpectedly ({exc})")
        self._unread -= 1
        if got != kind:
            self._fail(
                f"the {self.name} process failed: {value}" if got == "error" else f"unexpected {got!r}"
            )
        return value

    def _fail(self, why: str) -> Any:
        """Stop the process (its state is unknown now) and raise."""
        process, self._process = self._process, None
        if process is not None:
            process.stop()
        raise LaglessError(why)

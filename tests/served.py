"""Helpers of the tests that run ``lagless serve`` as real processes: a free port, a key
file, one served side with its output in files, a pair of them."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def key_file(path: Path, fill: int) -> Path:
    path.write_text(bytes([fill] * 16 + list(range(16))).hex() + "\n")
    return path


class Served:
    """One ``lagless serve`` process, its output in files."""

    def __init__(self, tmp: Path, side: str, args: list[str], scenario: str = "direct") -> None:
        self.side = side
        self.out_path = tmp / f"{side}.stdout"
        self.err_path = tmp / f"{side}.stderr"
        with self.out_path.open("w") as out, self.err_path.open("w") as err:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "lagless.cli", "serve", side, scenario, *args],
                stdout=out,
                stderr=err,
            )

    @property
    def stderr(self) -> str:
        return self.err_path.read_text()

    @property
    def stdout(self) -> str:
        return self.out_path.read_text()

    def wait(self, timeout: float) -> int:
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)
            raise AssertionError(f"{self.side} did not end within {timeout} s:\n{self.stderr}") from None

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(5)


def serve_pair(
    tmp: Path,
    common: list[str],
    remote: Sequence[str] = (),
    local: Sequence[str] = (),
    scenario: str = "direct",
) -> tuple[Served, Served]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    r = Served(tmp, "remote", ["--listen", endpoint, *common, *remote], scenario)
    time.sleep(0.3)  # the connector retries anyway; this only saves it a few tries
    return r, Served(tmp, "local", ["--connect", endpoint, *common, *local], scenario)

"""The environment's lock: ``requirements.lock``, made from ``pyproject.toml`` by uv, and
checked against it.

    python tools/lock.py             make the lock anew, keeping locked versions where they
                                     still fit (``make lock``)
    python tools/lock.py --upgrade   make it anew with every package at its newest allowed
                                     version (``make lock UPGRADE=1``)
    python tools/lock.py --check     exit 1 with one line on stderr when the lock and
                                     ``pyproject.toml`` disagree (part of ``make test``)

The lock holds every runtime and development dependency (every extra but the hardware
ones that ``[tool.lagless.lock] unlocked-extras`` names: the input devices' libraries, which
need their makers' SDKs and drivers and are installed by the user with the device), the build backend
(``build-system.requires``) and pip itself, each with an exact version and the sha256 of
every file PyPI has for it. It is universal (``uv pip compile --universal``): one file for
every platform and every Python the project allows, with environment markers where a
package's version differs between them. Its first line is a digest of the inputs it was
made from, so that any edit of the requirements in ``pyproject.toml`` without a new lock
is caught, even one that the locked versions still satisfy.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

from packaging.markers import Marker, default_environment
from packaging.requirements import InvalidRequirement, Requirement
from packaging.utils import canonicalize_name
from packaging.version import InvalidVersion, Version

__all__ = [
    "INSTALLER",
    "LOCK_NAME",
    "Inputs",
    "LockError",
    "Pin",
    "check",
    "make",
    "read_inputs",
    "read_lock",
]

ROOT = Path(__file__).resolve().parent.parent
LOCK_NAME = "requirements.lock"
INSTALLER = ("pip",)
"""Locked beside the project's own requirements: the installer that installs the lock."""
LOWEST_PYTHON = "3.11"
"""The Python the lock is resolved for (``requires-python``'s lower bound); being
universal, it covers the newer ones too."""
_DIGEST_PREFIX = "# inputs: sha256:"


class LockError(Exception):
    """The lock cannot be made or read; the message is one line."""


@dataclass(frozen=True)
class Pin:
    """One locked package: its exact version, and the environments it is for (a PEP 508
    marker, "" for every environment)."""

    name: str
    version: Version
    marker: str

    def applies(self, environment: dict[str, str]) -> bool:
        """Whether this pin is the one installed in ``environment`` (packaging's marker keys)."""
        return not self.marker or Marker(self.marker).evaluate(environment)


@dataclass(frozen=True)
class Inputs:
    """What the lock is made from, each list sorted."""

    requires_python: str
    dependencies: tuple[str, ...]
    extras: dict[str, tuple[str, ...]]
    build: tuple[str, ...]
    """``build-system.requires``: the build backend, locked so that the package itself
    installs without resolving anything."""
    installer: tuple[str, ...] = INSTALLER

    def digest(self) -> str:
        """The sha256 (hex) of these inputs in canonical JSON."""
        fields = {
            "requires-python": self.requires_python,
            "dependencies": self.dependencies,
            "optional-dependencies": self.extras,
            "build-system": self.build,
            "installer": self.installer,
        }
        text = json.dumps(fields, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def requirements(self, environment: dict[str, str]) -> list[Requirement]:
        """Every requirement that applies in ``environment``, each extra's included."""
        groups = [("", self.dependencies), *self.extras.items(), ("", self.build), ("", self.installer)]
        wanted = []
        for extra, texts in groups:
            for text in texts:
                try:
                    req = Requirement(text)
                except InvalidRequirement as exc:
                    raise LockError(f"pyproject.toml has a bad requirement {text!r}: {exc}") from None
                if req.marker is None or req.marker.evaluate({**environment, "extra": extra}):
                    wanted.append(req)
        return wanted


def _strings(value: object, where: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(item, str) for item in value):
        raise LockError(f"pyproject.toml's {where} must be a list of strings")
    return tuple(sorted(value))


def read_inputs(path: Path) -> Inputs:
    """The lock's inputs as the ``pyproject.toml`` at ``path`` gives them."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise LockError(f"cannot read {path.name}: {exc}") from None
    project, build = data.get("project"), data.get("build-system")
    if not isinstance(project, dict) or not isinstance(build, dict):
        raise LockError(f"{path.name} has no [project] or no [build-system] table")
    extras = project.get("optional-dependencies", {})
    if not isinstance(extras, dict):
        raise LockError(f"{path.name}'s optional-dependencies must be a table")
    unlocked = _strings(
        data.get("tool", {}).get("lagless", {}).get("lock", {}).get("unlocked-extras", []), "unlocked-extras"
    )
    extras = {name: reqs for name, reqs in extras.items() if name not in unlocked}
    return Inputs(
        requires_python=str(project.get("requires-python", "")),
        dependencies=_strings(project.get("dependencies", []), "dependencies"),
        extras={name: _strings(reqs, f"extra {name!r}") for name, reqs in sorted(extras.items())},
        build=_strings(build.get("requires", []), "build-system.requires"),
    )


def read_lock(text: str) -> tuple[str | None, dict[str, list[Pin]]]:
    """The digest line's value (None if there is none) and the pins, by canonical name."""
    digest = None
    pins: dict[str, list[Pin]] = {}
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if line.startswith(_DIGEST_PREFIX):
            digest = line.removeprefix(_DIGEST_PREFIX).split()[0]
        if not line or line.startswith(("#", "--")):
            continue
        spec = line.removesuffix("\\").strip()
        try:
            req = Requirement(spec)
            (only,) = req.specifier
            if only.operator != "==":
                raise ValueError(only.operator)
            version = Version(only.version)
        except (InvalidRequirement, InvalidVersion, ValueError):
            raise LockError(f"{LOCK_NAME} line {number} is not an exact pin: {spec!r}") from None
        name = canonicalize_name(req.name)
        pins.setdefault(name, []).append(Pin(name, version, str(req.marker) if req.marker else ""))
    return digest, pins


def _environment() -> dict[str, str]:
    """This interpreter's marker environment."""
    return {key: str(value) for key, value in default_environment().items()}


def check(pyproject_path: Path, lock_path: Path) -> str | None:
    """The first disagreement between ``pyproject.toml`` and the lock, as one line, or None.

    Checked: the lock exists and holds only exact pins; every requirement that applies here
    has a pin for this environment within its specifier; the lock's digest is that of
    today's inputs (so an edit that the pins still satisfy is caught too).
    """
    try:
        wanted = read_inputs(pyproject_path)
        if not lock_path.is_file():
            return f"{lock_path.name} is missing: run make lock"
        digest, pins = read_lock(lock_path.read_text(encoding="utf-8"))
        environment = _environment()
        for req in wanted.requirements(environment):
            here = [pin for pin in pins.get(canonicalize_name(req.name), []) if pin.applies(environment)]
            if not here:
                return f"{req} is in pyproject.toml but not in {lock_path.name}: run make lock"
            for pin in here:
                if not req.specifier.contains(pin.version, prereleases=True):
                    return (
                        f"pyproject.toml asks for {req} but {lock_path.name} pins "
                        f"{pin.name}=={pin.version}: run make lock"
                    )
        if digest != wanted.digest():
            return (
                f"{lock_path.name} was made from other requirements than pyproject.toml's "
                "of today: run make lock"
            )
    except LockError as exc:
        return str(exc)
    return None


def _uv() -> str:
    """The uv that the lock itself installs (beside this Python), else one on PATH."""
    beside = Path(sys.executable).parent / "uv"
    found = str(beside) if beside.is_file() else shutil.which("uv")
    if found is None:
        raise LockError("uv is not installed (it comes with the dev extra: make test installs it)")
    return found


def make(root: Path = ROOT, *, upgrade: bool = False) -> Path:
    """Resolve the lock anew with uv and write it with its digest line; returns its path."""
    wanted = read_inputs(root / "pyproject.toml")
    # pyproject.toml gives the dependencies and the extras; the build backend and the
    # installer come in on stdin (uv reads no build-system table).
    extra_inputs = "".join(f"{text}\n" for text in (*wanted.build, *wanted.installer))
    command = [
        _uv(), "pip", "compile", "pyproject.toml", "-",
        *(f"--extra={name}" for name in wanted.extras), "--universal", "--generate-hashes",
        "--python-version", LOWEST_PYTHON,
        "--custom-compile-command", "make lock",
        "--output-file", LOCK_NAME,
    ]  # fmt: skip
    if upgrade:
        command.append("--upgrade")
    env = {**os.environ, "UV_NO_PROGRESS": "1"}
    done = subprocess.run(
        command, cwd=root, input=extra_inputs, text=True, capture_output=True, env=env, check=False
    )
    if done.returncode != 0:
        raise LockError("uv pip compile failed: " + " ".join(done.stderr.split())[-400:])
    lock = root / LOCK_NAME
    body = lock.read_text(encoding="utf-8")
    if body.startswith(_DIGEST_PREFIX):  # uv keeps the first comment lines of the old lock
        body = body.split("\n", 1)[1]
    lock.write_text(
        f"{_DIGEST_PREFIX}{wanted.digest()} (pyproject.toml's requirements)\n{body}", encoding="utf-8"
    )
    return lock


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tools/lock.py", description="Make or check requirements.lock.")
    parser.add_argument("--check", action="store_true", help="only check the lock against pyproject.toml")
    parser.add_argument("--upgrade", action="store_true", help="every package at its newest allowed version")
    parser.add_argument("--root", type=Path, default=ROOT, help="the project's folder (default: this one)")
    args = parser.parse_args(argv)
    if args.check:
        problem = check(args.root / "pyproject.toml", args.root / LOCK_NAME)
        if problem is not None:
            print(f"lock: {problem}", file=sys.stderr)
            return 1
        return 0
    try:
        lock = make(args.root, upgrade=args.upgrade)
        _, pins = read_lock(lock.read_text(encoding="utf-8"))
    except LockError as exc:
        print(f"lock: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {lock.name}: {sum(len(p) for p in pins.values())} pins; now run make test")
    return 0


if __name__ == "__main__":
    sys.exit(main())

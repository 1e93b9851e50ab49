"""The committed lock (``requirements.lock``): it agrees with ``pyproject.toml``, the test
environment is exactly its pins, and ``tools/lock.py --check`` refuses, in one line, a
``pyproject.toml`` edited without a new lock."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parent.parent
TOOL = ROOT / "tools" / "lock.py"


def _load_tool() -> ModuleType:
    spec = importlib.util.spec_from_file_location("lock_tool", TOOL)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


lock = _load_tool()


def _project_copy(tmp_path: Path, edit: tuple[str, str] | None = None) -> Path:
    """A folder holding the lock and ``pyproject.toml``, the latter with one text replaced."""
    shutil.copy(ROOT / lock.LOCK_NAME, tmp_path / lock.LOCK_NAME)
    text = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    if edit is not None:
        old, new = edit
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    (tmp_path / "pyproject.toml").write_text(text, encoding="utf-8")
    return tmp_path


def _check(root: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(TOOL), "--check", "--root", str(root)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def _one_line_refusal(done: subprocess.CompletedProcess[str]) -> str:
    assert done.returncode == 1, done
    assert done.stdout == ""
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("lock: ") and lines[0].endswith("run make lock"), lines[0]
    return lines[0]


def test_the_committed_lock_agrees_with_pyproject() -> None:
    assert lock.check(ROOT / "pyproject.toml", ROOT / lock.LOCK_NAME) is None
    done = _check(ROOT)
    assert (done.returncode, done.stderr) == (0, "")


def test_every_pin_is_exact_and_hashed() -> None:
    text = (ROOT / lock.LOCK_NAME).read_text(encoding="utf-8")
    _, pins = lock.read_lock(text)
    for name in ("numpy", "mujoco", "mypy", "pip", "setuptools", "uv"):
        assert name in pins, name
    lines = text.split("\n")
    entries = [k for k, line in enumerate(lines) if line and not line.startswith((" ", "#"))]
    assert len(entries) == sum(len(p) for p in pins.values())
    # Every entry continues onto a sha256 line (pip's --require-hashes needs one for each).
    for k in entries:
        assert lines[k].endswith(" \\") and lines[k + 1].startswith("    --hash=sha256:"), lines[k]


def test_the_test_environment_is_the_lock() -> None:
    _, pins = lock.read_lock((ROOT / lock.LOCK_NAME).read_text(encoding="utf-8"))
    environment = lock._environment()
    differing = []
    for name, candidates in pins.items():
        for pin in candidates:
            if pin.applies(environment):
                try:
                    installed = metadata.version(name)
                except metadata.PackageNotFoundError:
                    installed = "absent"
                if installed != str(pin.version):
                    differing.append(f"{name} {installed} (locked {pin.version})")
    assert not differing, "not the locked environment (make test builds it): " + ", ".join(differing)


def test_a_bound_raised_past_the_lock_is_refused_by_name(tmp_path: Path) -> None:
    root = _project_copy(tmp_path, ('"numpy>=1.26"', '"numpy>=99"'))
    line = _one_line_refusal(_check(root))
    assert "numpy>=99" in line and "numpy==" in line


def test_a_bound_raised_within_the_lock_is_refused_too(tmp_path: Path) -> None:
    # The locked numpy still satisfies >=2.0, but the lock was not made from it.
    root = _project_copy(tmp_path, ('"numpy>=1.26"', '"numpy>=2.0"'))
    assert "made from other requirements" in _one_line_refusal(_check(root))


def test_a_dependency_added_but_not_locked_is_refused_by_name(tmp_path: Path) -> None:
    root = _project_copy(tmp_path, ('"numba>=0.60",', '"numba>=0.60",\n    "tyro>=0.8",'))
    assert _one_line_refusal(_check(root)).startswith("lock: tyro>=0.8 is in pyproject.toml but not in")


def test_a_dev_tool_raised_past_the_lock_is_refused(tmp_path: Path) -> None:
    root = _project_copy(tmp_path, ('"mypy>=1.10"', '"mypy>=99"'))
    assert "mypy>=99" in _one_line_refusal(_check(root))


def test_a_missing_lock_is_one_line(tmp_path: Path) -> None:
    root = _project_copy(tmp_path)
    (root / lock.LOCK_NAME).unlink()
    assert "missing" in _one_line_refusal(_check(root))


@pytest.mark.parametrize(
    "line", ["numpy>=2.0 \\", "numpy \\", "numpy==2.4.6,<3 \\", "this is not a requirement"]
)
def test_a_lock_line_that_is_no_exact_pin_is_refused(line: str) -> None:
    with pytest.raises(lock.LockError, match="is not an exact pin"):
        lock.read_lock(f"# header\n{line}\n    --hash=sha256:00\n")


def test_a_pin_applies_by_its_marker() -> None:
    _, pins = lock.read_lock("a==1 ; python_full_version < '3.0' \\\nb==2 \\\n")
    environment = lock._environment()
    assert not pins["a"][0].applies(environment)
    assert pins["b"][0].applies(environment)


def test_the_digest_ignores_order_but_not_bounds() -> None:
    base = lock.Inputs(">=3.11", ("a>=1", "b>=2"), {"dev": ("c",)}, ("setuptools>=77",))
    reordered = lock.Inputs(">=3.11", tuple(sorted(("b>=2", "a>=1"))), {"dev": ("c",)}, ("setuptools>=77",))
    raised = lock.Inputs(">=3.11", ("a>=1", "b>=3"), {"dev": ("c",)}, ("setuptools>=77",))
    assert base.digest() == reordered.digest() != raised.digest()

"""The package as users install it: a wheel built from the sources, installed into a
throwaway environment, carries every file of the package and runs from there.

The throwaway environment gets lagless from the wheel alone. Its dependencies are the
locked ones this test runs in, seen through a ``.pth`` path to this environment's
site-packages (installing them again would take minutes); site-packages' own ``.pth``
files are not read along such a path, so this environment's editable lagless stays out.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "src" / "lagless"


def _package_files() -> set[str]:
    """Every file of the package in the source tree, as the wheel names it (lagless/...)."""
    files = set()
    for path in PACKAGE.rglob("*"):
        if path.is_file() and "__pycache__" not in path.parts:
            files.add(path.relative_to(PACKAGE.parent).as_posix())
    return files


def _run(command: list[str], cwd: Path, env: dict[str, str], timeout: float = 180) -> str:
    done = subprocess.run(
        command, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False
    )
    assert done.returncode == 0, f"{command} exited {done.returncode}:\n{done.stdout}\n{done.stderr}"
    return done.stdout


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A wheel built with the locked build backend, from a copy of the sources (so that no
    build folder lands in the work tree)."""
    work = tmp_path_factory.mktemp("wheel")
    source = work / "source"
    source.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, source / name)
    shutil.copytree(PACKAGE, source / "src" / "lagless", ignore=shutil.ignore_patterns("__pycache__"))
    dist = work / "dist"
    env = {**os.environ, "PIP_NO_INDEX": "1"}  # the build must need nothing from outside
    _run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "-w",
            str(dist),
            ".",
        ],
        source,
        env,
    )
    (built,) = dist.glob("lagless-*.whl")
    return built


@pytest.fixture(scope="module")
def installed(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str]]:
    """A new virtual environment with the wheel installed; its bin folder and an environment
    for running in it."""
    venv = tmp_path_factory.mktemp("venv") / "env"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], ROOT, dict(os.environ))
    python = venv / "bin" / "python"
    env = {key: value for key, value in os.environ.items() if key not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["PIP_NO_INDEX"] = "1"
    _run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet", "--no-deps", str(wheel)],
        ROOT,
        env,
    )
    purelib = _run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"], ROOT, env
    ).strip()
    (Path(purelib) / "locked_dependencies.pth").write_text(sysconfig.get_path("purelib") + "\n")
    return venv / "bin", env


def test_the_wheel_carries_every_file_of_the_package(wheel: Path) -> None:
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
    carried = {name for name in names if name.startswith("lagless/")}
    assert carried == _package_files()
    assert "lagless/py.typed" in carried
    scenes = {name for name in carried if Path(name).parent.name == "scenes"}
    assert {"wall.xml", "curved_surface.xml", "book_and_plank.xml", "air_bearing_pod.xml"} <= {
        Path(name).name for name in scenes
    }
    (metadata,) = (name for name in names if name.endswith(".dist-info/entry_points.txt"))
    with zipfile.ZipFile(wheel) as archive:
        assert "lagless = lagless.cli:main" in archive.read(metadata).decode()


def test_lagless_runs_from_the_installed_wheel(
    installed: tuple[Path, dict[str, str]], tmp_path: Path
) -> None:
    bin_dir, env = installed
    scenes = sorted(name.removeprefix("lagless/") for name in _package_files() if name.endswith(".xml"))
    where = _run(
        [str(bin_dir / "python"), "-c", "import sys, lagless, importlib.resources as r; "
         "print(lagless.__file__); print(*(r.files('lagless').joinpath(s).is_file() for s in sys.argv[1:]))",
         *scenes],
        tmp_path,
        env,
    ).split()  # fmt: skip
    assert Path(where[0]).is_relative_to(bin_dir.parent), where  # not the sources, not the editable install
    assert len(scenes) == 4 and where[1:] == ["True"] * len(scenes), (scenes, where)

    listed = _run([str(bin_dir / "lagless"), "list"], tmp_path, env).splitlines()
    assert {line.split("\t")[0] for line in listed} >= {"direct", "xu_exploration", "catching"}

    metrics = json.loads(
        _run([str(bin_dir / "lagless"), "run", "direct", "--duration", "1", "--json"], tmp_path, env)
    )
    assert metrics["stable"] is True
    assert metrics["max_operator_force_N"] > 0

"""The package layout's rules, read from the imports of every module (not by running it):

- a system imports the core and the shared parts, never another system;
- the core and the shared parts import a system only in the registries that list them;
- the messages import nothing of the link, the live runtime, the safety layer or a system,
  so that any process can decode any message type;
- the report is generic: it imports no scenario and no system.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parent.parent / "src"
PACKAGE = SRC / "lagless"
REGISTRIES = {
    "lagless.scenarios",  # the scenarios, by name
    "lagless.scenarios.papers",  # the papers lagless reproduce knows
    "lagless.bench.suite",  # every system's bench entries
    "lagless.live.registry",  # the scenarios that can be served live
    "lagless.console.registry",  # the scenarios that have a console
    "lagless.scenarios.demo",  # the headline lagless demo shows
}


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> set[str]:
    """Every lagless module ``path`` imports, anywhere in it (functions included)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("lagless"):
            found.add(node.module)
            found |= {f"{node.module}.{alias.name}" for alias in node.names}
        elif isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name.startswith("lagless")}
    return found


MODULES = {_module_name(path): _imports(path) for path in PACKAGE.rglob("*.py")}


def _system(module: str) -> str | None:
    parts = module.split(".")
    return parts[2] if len(parts) > 2 and parts[1] == "systems" else None


def test_there_are_four_systems() -> None:
    assert {_system(m) for m in MODULES} - {None} == {"direct", "planar", "pointcloud", "space"}


@pytest.mark.parametrize("module", sorted(m for m in MODULES if _system(m)))
def test_a_system_imports_no_other_system(module: str) -> None:
    own = _system(module)
    others = sorted(name for name in MODULES[module] if _system(name) not in (None, own))
    assert not others, f"{module} imports {others}"


@pytest.mark.parametrize("module", sorted(m for m in MODULES if not _system(m) and m not in REGISTRIES))
def test_the_core_imports_a_system_only_in_its_registries(module: str) -> None:
    systems = sorted(name for name in MODULES[module] if _system(name))
    assert not systems, f"{module} imports {systems}"


def test_the_messages_stand_alone() -> None:
    forbidden = ("lagless.link", "lagless.live", "lagless.safety", "lagless.systems", "lagless.scenarios")
    assert not [name for name in MODULES["lagless.messages"] if name.startswith(forbidden)]


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m.startswith("lagless.report")))
def test_the_report_is_generic(module: str) -> None:
    registries = [n for n in MODULES[module] if n in REGISTRIES or n.startswith("lagless.systems")]
    assert not registries, f"{module} imports {registries}"


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m.startswith("lagless.link")))
def test_the_link_imports_no_part_above_it(module: str) -> None:
    above = ("lagless.operators", "lagless.systems", "lagless.scenarios", "lagless.live", "lagless.world")
    assert not [name for name in MODULES[module] if name.startswith(above)]


ENTRY_MODULES = sorted(
    m
    for m in MODULES
    if _system(m) and m.rsplit(".", 1)[1] in {"scenario", "willaert", "exploration", "wave_comparator",
                                              "catching", "contact", "reproduce", "remote", "world"}
) + sorted(REGISTRIES) + ["lagless.cli", "lagless.report", "lagless.messages"]  # fmt: skip


def test_every_entry_module_imports_first_in_a_fresh_process() -> None:
    """Import cycles show only when a module is the first of its cycle to be imported: each
    entry module is imported with no lagless module loaded before it."""
    import subprocess
    import sys

    child = (
        "import importlib, sys\n"
        "failed = []\n"
        "for name in sys.argv[1:]:\n"
        "    for loaded in [m for m in sys.modules if m == 'lagless' or m.startswith('lagless.')]:\n"
        "        del sys.modules[loaded]\n"
        "    try:\n"
        "        importlib.import_module(name)\n"
        "    except ImportError as exc:\n"
        "        failed.append(f'{name}: {exc}')\n"
        "print('\\n'.join(failed))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", child, *ENTRY_MODULES],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "", done.stdout
    assert len(ENTRY_MODULES) > 20

"""The papers ``lagless reproduce`` knows, by the name the command line uses: each system's
reproduction (it imports every system's reproduce module, codecs and figures included, so
the command line imports it only to reproduce)."""

from __future__ import annotations

from lagless.report.reproduce import PaperReproduction
from lagless.systems.planar.reproduce import WILLAERT_FIGURES, reproduce_willaert
from lagless.systems.pointcloud.reproduce import XU_FIGURES, reproduce_xu
from lagless.systems.space.reproduce import SPACE_FIGURES, reproduce_space

__all__ = ["PAPERS"]

PAPERS: dict[str, PaperReproduction] = {
    "willaert": PaperReproduction(reproduce_willaert, WILLAERT_FIGURES),
    "xu": PaperReproduction(reproduce_xu, XU_FIGURES),
    "space": PaperReproduction(reproduce_space, SPACE_FIGURES),
}
"""The papers ``lagless reproduce`` knows, by name."""

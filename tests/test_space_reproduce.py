"""``lagless reproduce space``'s long-delay section and figure, on synthetic sweep cells (the
whole reproduction takes minutes; its sweep is tested in ``test_sweep``)."""

from __future__ import annotations

from pathlib import Path

from lagless.systems.space.reproduce import LONG_DELAYS, TABLE_I, _long_delay_lines, _trend, plot_long_delays


def _cells() -> dict[tuple[str, float], dict[str, int]]:
    cells = {
        cell: {"catches": c, "misses": m, "hits": h, "trials": c + m} for cell, (c, m, h) in TABLE_I.items()
    }
    for delay in LONG_DELAYS:
        cells[("full", delay)] = {"catches": 1, "misses": 4, "hits": 3, "trials": 5}
    return cells


def test_the_long_delays_are_a_section_of_their_own_and_do_not_change_table_i_s_verdict() -> None:
    cells = _cells()
    full, degrade = _trend(cells)
    assert full and degrade  # the paper's own numbers: the long delays' misses do not count
    text = "\n".join(_long_delay_lines(cells, (2.8, 4.0)))
    assert "| 10 | 1 / 4 / 3 | 0.20 (0.04 to 0.62) |" in text  # Wilson 95 % for 1 of 5
    assert "| 0.5 | 5 / 0 / 0 | 1.00 (0.57 to 1.00) |" in text
    assert "2.8 s to 4.0 s after its push" in text


def test_the_long_delay_figure_is_drawn(tmp_path: Path) -> None:
    path = plot_long_delays(_cells(), (2.8, 4.0), tmp_path / "long.png")
    assert path.stat().st_size > 10_000

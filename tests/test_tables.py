"""Tables as the command line prints them: boxed on a terminal, TAB-separated lines elsewhere."""

from __future__ import annotations

import io

from rich.console import Console
from rich.table import Table
from rich.text import Text

from lagless.tables import plain_lines, print_table


def _table() -> Table:
    table = Table(title="costs", caption="medians of 5 runs")
    table.add_column("what")
    table.add_column("p50 [µs]", justify="right")
    table.add_row("a tick", "46.5")
    table.add_section()
    table.add_row(Text("tab\tand\nbreak"), "")
    table.add_row("a long name " * 12, "1")  # longer than any console: never wrapped
    return table


def _printed(terminal: bool, bare: bool = False) -> str:
    out = io.StringIO()
    console = Console(file=out, force_terminal=terminal, width=60)
    print_table(console, _table(), bare=bare)
    return out.getvalue()


def test_a_pipe_gets_title_header_rows_and_caption_as_plain_lines() -> None:
    assert _printed(terminal=False).splitlines() == [
        "# costs",
        "what\tp50 [µs]",
        "a tick\t46.5",
        "tab and break\t",
        ("a long name " * 12) + "\t1",
        "# medians of 5 runs",
    ]


def test_bare_gives_only_the_rows() -> None:
    assert _printed(terminal=False, bare=True).splitlines() == plain_lines(_table())[2:-1]


def test_a_terminal_gets_the_boxed_table() -> None:
    text = _printed(terminal=True)
    assert "│" in text and "costs" in text and "\t" not in text
    assert max(len(line) for line in Text.from_ansi(text).plain.splitlines()) <= 60

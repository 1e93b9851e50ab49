"""How the command line prints a table: boxed on a terminal, plain lines for a script.

When the console is not a terminal (a pipe, a file, a test's capture), a table is written
as lines of cells separated by one TAB each, with no box drawing, colour or wrapping:

- its title as a comment line, ``# TITLE``;
- its column headers as one line;
- one line per row (section breaks are dropped);
- its caption as a comment line, ``# CAPTION``.

``bare=True`` leaves out the title, the headers and the caption, so that each line is one
row (``lagless list``). A TAB or a line break inside a cell becomes a space.
"""

from __future__ import annotations

from rich.console import Console, RenderableType
from rich.segment import Segment, Segments
from rich.table import Table
from rich.text import Text

__all__ = ["plain_lines", "print_table"]


def _plain(cell: RenderableType | None) -> str:
    if cell is None:
        return ""
    text = cell.plain if isinstance(cell, Text) else str(cell)
    return " ".join(text.replace("\t", " ").splitlines())


def plain_lines(table: Table, *, bare: bool = False) -> list[str]:
    """The table as TAB-separated lines (see the module's docstring)."""
    lines = []
    if not bare and table.title:
        lines.append(f"# {_plain(table.title)}")
    if not bare and table.show_header:
        lines.append("\t".join(_plain(column.header) for column in table.columns))
    for cells in zip(*(column.cells for column in table.columns), strict=True):
        lines.append("\t".join(_plain(cell) for cell in cells))
    if not bare and table.caption:
        lines.append(f"# {_plain(table.caption)}")
    return lines


def print_table(console: Console, table: Table, *, bare: bool = False) -> None:
    """Print ``table`` boxed if ``console`` is a terminal, else as :func:`plain_lines`."""
    if console.is_terminal:
        console.print(table)
        return
    # Segments as they are: no markup, tab expansion, wrapping or cropping (and a recording
    # console records them).
    lines = Segments(Segment(f"{line}\n") for line in plain_lines(table, bare=bare))
    console.print(lines, end="", crop=False, soft_wrap=True)

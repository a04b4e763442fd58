"""Tables of the command line that fit the terminal: optional columns are dropped, never truncated.

Every column says how soon it may go (``drop``: 0 = always shown, higher = dropped first). A
table is measured at the console's width and the most droppable columns are removed until its
narrowest layout fits (a column with no figure in it goes first); cells are never cut with an
ellipsis (headers wrap at spaces, cells fold only if even the required columns cannot fit). An
80-column terminal, or a pipe (rich's width is 80 there, ``COLUMNS`` overrides), gets the
essential columns; a wide terminal sees them all. Print them with
``tidyplan.cli.console.print_table``: plain text is soft-wrapped off a terminal, tables are not.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

from rich import box
from rich.console import Console
from rich.cells import cell_len
from rich.table import Table
from rich.text import Text

#: a rule under the header, two spaces between columns, no outer frame: the least width per column
_BOX = box.SIMPLE_HEAD


@dataclass(frozen=True)
class Col:
    """One column: its header, justification and how soon it is dropped (0 = never)."""

    header: str
    justify: str = "right"
    drop: int = 0


def _table(cols: Sequence[Col], rows: Sequence[Sequence[str]], shown: Sequence[bool],
           title: Optional[str] = None, width: Optional[int] = None) -> Table:
    t = Table(title=title, box=_BOX, show_edge=False, pad_edge=False, padding=(0, 0, 0, 1),
              title_justify="left", title_style="bold")
    widths = _column_widths(cols, rows, shown, width)
    for c, w in zip((c for c, on in zip(cols, shown) if on), widths):
        t.add_column(Text(c.header), justify=c.justify, overflow="fold", width=w)
    for r in rows:  # Text, not str: "[s=0.5]" or "Optional[int]" are not rich markup
        t.add_row(*(Text(str(cell)) for cell, on in zip(r, shown) if on))
    return t


def _column_widths(cols, rows, shown, width: Optional[int]) -> list[Optional[int]]:
    """Explicit widths when the table must wrap to fit ``width``: every column gets its longest
    word, then the spare width goes to the columns that need the least to show whole (rich's own
    shrinking may fold a number that would have fit)."""
    idx = [i for i, on in enumerate(shown) if on]
    natural = [max([cell_len(cols[i].header)] + [cell_len(r[i]) for r in rows]) for i in idx]
    least = [max([_longest_word(cols[i].header)] + [_longest_word(r[i]) for r in rows]) for i in idx]
    sep = 2 * max(0, len(idx) - 1)
    if width is None or sum(natural) + sep <= width:
        return [None] * len(idx)
    out = list(least)
    spare = width - sum(least) - sep
    for k in sorted(range(len(idx)), key=lambda k: natural[k] - least[k]):
        give = max(0, min(spare, natural[k] - least[k]))
        out[k] += give
        spare -= give
    return out


def _blank(cell) -> bool:
    return str(cell).strip() in ("", "-")


def _longest_word(text: str) -> int:
    return max((cell_len(w) for w in str(text).split()), default=0)


def min_width(cols: Sequence[Col], rows: Sequence[Sequence[str]], shown: Sequence[bool]) -> int:
    """The narrowest the table can be without cutting a word: per column its longest header or
    cell word, plus two characters between columns (a rule character and one of padding)."""
    widths = [max([_longest_word(c.header)] + [_longest_word(r[i]) for r in rows])
              for i, (c, on) in enumerate(zip(cols, shown)) if on]
    return sum(widths) + 2 * max(0, len(widths) - 1)


def fit_columns(console: Console, cols: Sequence[Col], row_groups: Sequence[Sequence[Sequence[str]]]) -> list[bool]:
    """Which columns to show so that every group's table fits ``console.width``: drop first the
    droppable columns that hold no figure at all (every cell ``-`` or empty), then those with the
    highest ``drop`` (ties: the rightmost first), until all fit or only required ones are left."""
    shown = [True] * len(cols)
    blank = [all(_blank(r[i]) for rows in row_groups for r in rows) for i in range(len(cols))]
    order = sorted((i for i, c in enumerate(cols) if c.drop > 0), key=lambda i: (not blank[i], -cols[i].drop, -i))
    while True:
        widest = max((min_width(cols, rows, shown) for rows in row_groups), default=0)
        if widest <= console.width or not order:
            return shown
        shown[order.pop(0)] = False


def fitted_tables(console: Console, cols: Sequence[Col], groups: Sequence[tuple[Optional[str], Sequence[Sequence[str]]]]
                  ) -> tuple[list[Table], list[str]]:
    """One table per ``(title, rows)`` group, all with the same columns, fitted to the console;
    also returns the headers that were dropped for lack of width."""
    shown = fit_columns(console, cols, [rows for _, rows in groups])
    hidden = [c.header for c, on in zip(cols, shown) if not on]
    return [_table(cols, rows, shown, title, console.width) for title, rows in groups], hidden


def fitted_table(console: Console, cols: Sequence[Col], rows: Sequence[Sequence[str]],
                 title: Optional[str] = None) -> tuple[Table, list[str]]:
    """``fitted_tables`` for a single table."""
    (t,), hidden = fitted_tables(console, cols, [(title, rows)])
    return t, hidden

"""The command line's consoles: plain text is never hard-wrapped off a terminal, tables always fit.

rich wraps every printed line at the console's width, and a pipe gets a width too (``COLUMNS``,
else 80), so ``tidyplan validate FILE | grep 'all feasible'`` would depend on the terminal and on
the length of the file's path. Off a terminal these consoles soft-wrap instead: one message is one
line however long. On a terminal rich wraps at the terminal's width as usual. Tables are the
exception both ways: they are fitted to the width (``tidyplan.cli.tables``) and printed with
``print_table``, which lays them out at that width even where plain text is soft-wrapped.
"""

from __future__ import annotations

from rich.console import Console
from rich.table import Table


def make_console(*, stderr: bool = False) -> Console:
    """stdout's (or stderr's) console: no emoji or highlighting; soft-wrapped when not a terminal."""
    console = Console(stderr=stderr, highlight=False, emoji=False)
    console.soft_wrap = not console.is_terminal
    return console


def print_table(console: Console, table: Table) -> None:
    """Print a fitted table laid out at the console's width (its title wrapped to it as well)."""
    console.print(table, soft_wrap=False)

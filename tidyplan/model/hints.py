"""Did-you-mean hints for error messages about untrusted input (keys, names, modes).

Kept apart from ``scenario`` so that every loader (scenario files, map files) can use them
without importing each other."""

from __future__ import annotations

import difflib
from typing import Any

import tidyplan.model.limits as L


def did_you_mean(word: str, choices) -> str:
    """``; did you mean 'x'?`` when one of ``choices`` is close to ``word``, else ``""``."""
    close = difflib.get_close_matches(str(word)[: L.MAX_STRING], [str(c) for c in choices], n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def suggest(word: Any, choices) -> str:
    """``; did you mean 'x'? expected one of: a, b`` (the first part only when one is close)."""
    hint = did_you_mean(str(word), choices)
    return (hint + " expected" if hint else "; expected") + f" one of: {', '.join(map(str, choices))}"

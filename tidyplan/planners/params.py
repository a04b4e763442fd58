"""What values each planner parameter takes, declared once beside its dataclass field.

Example::

    import tidyplan.planners.params as P

    @dataclass
    class MyPlanner(Planner):
        depth: int = P.integer(3, 1, 100)          # an integer in 1..100
        c: float = P.number(1.0, 0)                # a finite number >= 0
        seed: int = P.seed()                       # an integer in 0..2**63 - 1
        mode: str = P.choice("fast", "fast", "exact")

A declaration is a ``Param`` in the field's metadata. ``Planner`` checks every declared field when
it is constructed (``MyPlanner(c=nan)`` and ``make_planner("mcts", c=nan)`` raise
``PlannerParameterError``, a ``ValueError``, naming the parameter), and the scenario-file loader
(``tidyplan.planners.specs``) checks a file's values with the same ``Param.problem`` before
anything is constructed, so that the two cannot disagree. Floats are finite unless a field says
``inf=True``; integers are never bools or floats; seeds are ``0..2**63 - 1`` everywhere (what the
planners' own generators and numpy's take). ``tidyplan planners NAME`` shows each range.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable, Optional

import numpy as np

from tidyplan.errors import PlannerParameterError

#: The metadata key of a field's ``Param``.
PARAM = "tidyplan.param"
INT64_MAX = 2**63 - 1
#: Largest seed of every planner (its generators are seeded from an int64).
SEED_MAX = INT64_MAX
#: Deepest tree a tree search may be asked for (``tidyplan.search.tree`` keeps ``max_depth + 1``
#: scratch slots per search).
MAX_DEPTH = 100_000


def _int_text(v: int) -> str:
    return "2**63 - 1" if v == INT64_MAX else str(v)


def _shown(v: Any, limit: int = 60) -> str:
    text = repr(v.item() if isinstance(v, np.generic) else v)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _is_real(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


@dataclass(frozen=True)
class Param:
    """The values one parameter takes: ``kind`` ("int", "float", "bool", "choice" or "custom")
    and its range; ``none`` admits None, ``inf`` admits infinities (floats). A "custom" kind
    (a value of several forms, e.g. mcts's ``rollout``) is ``check(value) -> bool`` with ``text``
    saying what it accepts."""

    kind: str
    lo: float = -math.inf
    hi: float = math.inf
    open_lo: bool = False
    open_hi: bool = False
    none: bool = False
    inf: bool = False
    choices: tuple = ()
    check: Optional[Callable[[Any], bool]] = None
    text: str = ""

    def accepts(self, v: Any) -> bool:
        if v is None:
            return self.none
        if self.kind == "int":
            return _is_int(v) and self.lo <= v <= self.hi
        if self.kind == "float":
            if not _is_real(v) or math.isnan(v) or (math.isinf(v) and not self.inf):
                return False
            return (v > self.lo if self.open_lo else v >= self.lo) and (v < self.hi if self.open_hi else v <= self.hi)
        if self.kind == "bool":
            return isinstance(v, (bool, np.bool_))
        if self.kind == "choice":
            return isinstance(v, str) and v in self.choices
        return bool(self.check(v)) if self.check is not None else True

    def problem(self, v: Any) -> Optional[str]:
        """``expected <range>, got <value>`` when ``v`` is outside the range, else None."""
        return None if self.accepts(v) else f"expected {self.describe()}, got {_shown(v)}"

    def describe(self) -> str:
        """The range in words: ``an integer in 1..2**63 - 1``, ``a finite number in (0, 1]``."""
        if self.kind == "int":
            text = f"an integer in {_int_text(int(self.lo))}..{_int_text(int(self.hi))}"
        elif self.kind == "float":
            text = ("a number" if self.inf else "a finite number") + self._interval()
        elif self.kind == "bool":
            text = "true or false"
        elif self.kind == "choice":
            text = "one of " + ", ".join(repr(c) for c in self.choices)
        else:
            text = self.text
        return text + (" or None" if self.none else "")

    def short(self) -> str:
        """The range in a few characters, for ``tidyplan planners NAME``: ``int 1..2**63 - 1``."""
        if self.kind == "int":
            text = f"int {_int_text(int(self.lo))}..{_int_text(int(self.hi))}"
        elif self.kind == "float":
            text = "float" + self._interval() + (" (inf allowed)" if self.inf else "")
        elif self.kind == "bool":
            text = "bool"
        elif self.kind == "choice":
            text = " | ".join(repr(c) for c in self.choices)
        else:
            text = self.text
        return text + (" | None" if self.none else "")

    def _interval(self) -> str:
        lo, hi = self.lo, self.hi
        if lo == -math.inf and hi == math.inf:
            return ""
        if hi == math.inf:
            return f" {'>' if self.open_lo else '>='} {lo:g}"
        if lo == -math.inf:
            return f" {'<' if self.open_hi else '<='} {hi:g}"
        return f" in {'(' if self.open_lo else '['}{lo:g}, {hi:g}{')' if self.open_hi else ']'}"


def _field(default: Any, param: Param) -> Any:
    return dataclasses.field(default=default, metadata={PARAM: param})


def integer(default: Any, lo: int = 0, hi: int = INT64_MAX, *, none: bool = False) -> Any:
    """A field holding an integer in ``lo..hi`` (bools and floats refused)."""
    return _field(default, Param("int", lo, hi, none=none))


def number(default: Any, lo: float = -math.inf, hi: float = math.inf, *, open_lo: bool = False,
           open_hi: bool = False, inf: bool = False, none: bool = False) -> Any:
    """A field holding a number in the interval (ints accepted; NaN never, infinities with ``inf``)."""
    return _field(default, Param("float", lo, hi, open_lo=open_lo, open_hi=open_hi, inf=inf, none=none))


def flag(default: bool) -> Any:
    """A field holding true or false."""
    return _field(default, Param("bool"))


def choice(default: str, *options: str) -> Any:
    """A field holding one of ``options`` (strings)."""
    return _field(default, Param("choice", choices=tuple(options)))


def seed(default: int = 0) -> Any:
    """A random seed: an integer in ``0..SEED_MAX``."""
    return integer(default, 0, SEED_MAX)


def custom(default: Any, check: Callable[[Any], bool], text: str) -> Any:
    """A field of several forms: ``check(value)`` says whether it is one; ``text`` says which."""
    return _field(default, Param("custom", check=check, text=text))


def param_of(f: dataclasses.Field) -> Optional[Param]:
    """The ``Param`` declared on a dataclass field (None when it has none)."""
    p = f.metadata.get(PARAM)
    return p if isinstance(p, Param) else None


def declared(cls: type) -> dict[str, Param]:
    """``{field name: Param}`` of a planner class's declared init fields."""
    if not dataclasses.is_dataclass(cls):
        return {}
    return {f.name: p for f in dataclasses.fields(cls) if f.init and (p := param_of(f)) is not None}


def check_params(planner: Any) -> None:
    """Raise ``PlannerParameterError`` for the first declared field of ``planner`` outside its
    range (``<planner>.<field>: expected ..., got ...``)."""
    for name, p in declared(type(planner)).items():
        problem = p.problem(getattr(planner, name))
        if problem is not None:
            raise PlannerParameterError(f"{getattr(planner, 'name', type(planner).__name__)}.{name}: {problem}")


__all__ = ["PARAM", "Param", "SEED_MAX", "INT64_MAX", "MAX_DEPTH", "check_params", "choice", "custom", "declared", "flag",
           "integer", "number", "param_of", "seed"]

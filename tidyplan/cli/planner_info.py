"""What ``tidyplan planners NAME`` says about one planner, generated from the class itself.

Parameters are the dataclass fields (name, default, type or declared range); each one's line of help comes from the
class docstring's ``Parameters:`` section, where lines read ``name: text`` (``a, b: text`` and
``a / b: text`` document several; deeper-indented lines continue the text). The listing cannot
drift from the code: a field is listed whether or not it is documented ("(undocumented)"), and
a docstring line for a name that is not a field is ignored. The default budget and, when the
class says so in ``iteration_means: ClassVar[str]``, what one iteration is are shown too.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
from dataclasses import dataclass
from typing import Optional

_NAME_LINE = re.compile(r"^(?P<names>[A-Za-z_]\w*(?:\s*[,/]\s*[A-Za-z_]\w*)*)\s*:(?!:)\s*(?P<text>.*)$")
UNDOCUMENTED = "(undocumented)"


@dataclass(frozen=True)
class ParamDoc:
    """One parameter of a planner: name, default (repr), type (as annotated) and its help."""

    name: str
    default: str
    type: str
    help: str


def docstring_params(doc: Optional[str]) -> dict[str, str]:
    """``{name: help}`` from the ``Parameters:`` section of a docstring (see the module doc)."""
    lines = inspect.cleandoc(doc or "").splitlines()
    try:
        start = next(i for i, ln in enumerate(lines) if ln.strip().rstrip(":").lower() == "parameters")
    except StopIteration:
        return {}
    out: dict[str, str] = {}
    current: list[str] = []
    base: Optional[int] = None
    for ln in lines[start + 1:]:
        if not ln.strip():
            continue
        indent = len(ln) - len(ln.lstrip())
        m = _NAME_LINE.match(ln.strip())
        if m and (base is None or indent <= base):
            base = indent if base is None else base
            current = [n.strip() for n in re.split(r"[,/]", m["names"])]
            for n in current:
                out[n] = m["text"].strip()
        elif current and base is not None and indent > base:
            for n in current:
                out[n] = (out[n] + " " + ln.strip()).strip()
        else:
            if base is not None and indent <= base:
                break  # a paragraph after the section ends it
    return {k: re.sub(r"``([^`]*)``", r"\1", v) for k, v in out.items()}


def _default(f: dataclasses.Field) -> str:
    if f.default is not dataclasses.MISSING:
        return repr(f.default)
    if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return repr(f.default_factory())  # type: ignore[misc]
    return "(required)"


def _type_name(t) -> str:
    if isinstance(t, str):
        return t
    return getattr(t, "__name__", None) or str(t).replace("typing.", "")


def planner_params(cls: type) -> list[ParamDoc]:
    """Every dataclass field of a planner class, in order, with its docstring help; the type is
    the declared range where the field has one (``tidyplan.planners.params``: ``float >= 0``)."""
    from tidyplan.planners.params import param_of

    if not dataclasses.is_dataclass(cls):
        return []
    docs = docstring_params(cls.__doc__)
    return [ParamDoc(f.name, _default(f), p.short() if (p := param_of(f)) is not None else _type_name(f.type),
                     docs.get(f.name) or UNDOCUMENTED)
            for f in dataclasses.fields(cls) if f.init]


def budget_text(budget) -> str:
    """A Budget in words: ``2 s``, ``20000 iterations``, ``unlimited``."""
    if budget is None:
        return "none"
    parts = ([f"{budget.iterations} iterations"] if budget.iterations is not None else []) + \
        ([f"{budget.seconds:g} s"] if budget.seconds is not None else [])
    return ", ".join(parts) or "unlimited"


def summary_line(cls: type) -> str:
    """The class docstring's first paragraph on one line (a summary that runs on past its first
    line is kept whole, never cut mid-sentence), ````code```` marks dropped."""
    doc = inspect.cleandoc(cls.__doc__ or "")
    first = re.split(r"\n\s*\n", doc, maxsplit=1)[0]
    return re.sub(r"``([^`]*)``", r"\1", " ".join(first.split()))

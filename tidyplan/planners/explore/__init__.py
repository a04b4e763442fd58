"""Baselines under partial observability (docs/observability.md): ``frontier``,
``frontier_ordering``, ``coverage`` and ``tour``; and ``observing_planners``, the planners that can act
when objects must be found first (those with an ``observing_controller``)."""

from __future__ import annotations


def observing_planners() -> list[str]:
    """Names of the registered planners that can act under ``observe:``."""
    from tidyplan.planners.base import _REGISTRY, available_planners

    available_planners()
    return sorted(n for n, cls in _REGISTRY.items() if callable(getattr(cls, "observing_controller", None)))

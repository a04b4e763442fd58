"""Moved to the bound library: ``tidyplan.search.bounds.static`` (this name stays importable)."""

from tidyplan.search.bounds.static import (StaticModel, build_static, max_ports, octile_model,  # noqa: F401
                                           static_bytes)

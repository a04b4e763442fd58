"""The seed paper's own model and methods, reproduced number for number.

This is *not* the canonical tidyplan model: it keeps the seed's lattice of (N+1) x (N+1) points,
items reached at their corners, and its reward quirks, so that its two published rows can be
reproduced exactly.  See docs/seed-compat.md.

    >>> from tidyplan.seed import reproduce_paper
    >>> rows = reproduce_paper()  # doctest: +SKIP
"""

from tidyplan.seed.baseline import seed_baseline
from tidyplan.seed.mdp import seed_value_iteration
from tidyplan.seed.reproduce import reproduce_paper, time_seed
from tidyplan.seed.result import SeedResult, SeedStats
from tidyplan.seed.scene import PAPER_SCENES, PaperScene, SeedScene
from tidyplan.seed.tables import SeedTables, build_tables

__all__ = [
    "PAPER_SCENES",
    "PaperScene",
    "SeedResult",
    "SeedScene",
    "SeedStats",
    "SeedTables",
    "build_tables",
    "reproduce_paper",
    "seed_baseline",
    "seed_value_iteration",
    "time_seed",
]

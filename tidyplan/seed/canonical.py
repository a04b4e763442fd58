"""The seed paper's scenes restated in the canonical model, to show what a consistent model and a
real optimum change on the same scene.

The canonical model has no 2 x 2 items: each item sits on the single cell of its seed centre, the
floor is the same (N+1) x (N+1) lattice of cells, and toss objects (whose receptacle the seed
never uses) are tossed into the recycling bin.
"""

from __future__ import annotations

from tidyplan.model.scenario import ObjectSpec, Scenario
from tidyplan.seed.scene import RECEPTACLE_NAMES, SeedScene

CANONICAL_NAMES = tuple(n.replace(" ", "_") for n in RECEPTACLE_NAMES)
TOSS_RECEPTACLE = "recycling_bin"


def to_canonical(scene: SeedScene, name: str = "") -> Scenario:
    """The canonical Scenario with the same start and item centres as a seed scene."""
    objects = [ObjectSpec(tuple(c), "toss", TOSS_RECEPTACLE, f"toss{k}") for k, c in enumerate(scene.toss)]
    objects += [
        ObjectSpec(tuple(c), "place", CANONICAL_NAMES[r], f"place{scene.nT + k}")
        for k, (c, r) in enumerate(zip(scene.place, scene.place_receptacle))
    ]
    return Scenario(
        width=scene.N + 1,
        height=scene.N + 1,
        start=tuple(scene.start),
        receptacles=tuple(zip(CANONICAL_NAMES, (tuple(c) for c in scene.receptacles))),
        objects=tuple(objects),
        name=name or f"seed{scene.label}",
    )

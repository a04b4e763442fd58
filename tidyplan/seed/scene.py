"""Scenes of the seed paper's model and its two published reference rows.

The seed model is a lattice of integer points ``0 <= x, y <= N`` (so (N+1) x (N+1) points).
Every item (object or receptacle) is a 2 x 2 square centred on an integer point and is reached
by standing on one of its four corners.  Objects come in scene order: toss objects first, then
place objects, each place object naming one of the four receptacles by index.
"""

from __future__ import annotations

from dataclasses import dataclass

Point = tuple[int, int]

#: Receptacle names, in the fixed index order the seed uses.
RECEPTACLE_NAMES: tuple[str, str, str, str] = (
    "drawer",
    "closet",
    "recycling bin",
    "black storage box",
)

#: Corner offsets in the seed's tie-break order: SW, NE, NW, SE.
CORNER_OFFSETS: tuple[Point, Point, Point, Point] = ((-1, -1), (1, 1), (-1, 1), (1, -1))


def corners(centre: Point) -> tuple[Point, Point, Point, Point]:
    """The four corners of the 2 x 2 item centred at ``centre``, in tie-break order SW, NE, NW, SE."""
    cx, cy = centre
    return tuple((cx + dx, cy + dy) for dx, dy in CORNER_OFFSETS)  # type: ignore[return-value]


@dataclass(frozen=True)
class SeedScene:
    """One scene of the seed model.

    Attributes:
        N: size parameter; the world is the lattice ``0..N`` x ``0..N``.
        start: the robot's start point.
        toss: centres of the toss objects, in scene order (object indices ``0..nT-1``).
        place: centres of the place objects, in scene order (object indices ``nT..n-1``).
        place_receptacle: for each place object, the index (0..3) of its receptacle.
        receptacles: centres of drawer, closet, recycling bin, black storage box (in that order).
    """

    N: int
    start: Point
    toss: tuple[Point, ...]
    place: tuple[Point, ...]
    place_receptacle: tuple[int, ...]
    receptacles: tuple[Point, Point, Point, Point]

    def __post_init__(self) -> None:
        # Normalise to tuples so that scenes built from lists stay hashable and immutable.
        object.__setattr__(self, "start", tuple(self.start))
        object.__setattr__(self, "toss", tuple(tuple(c) for c in self.toss))
        object.__setattr__(self, "place", tuple(tuple(c) for c in self.place))
        object.__setattr__(self, "place_receptacle", tuple(int(r) for r in self.place_receptacle))
        object.__setattr__(self, "receptacles", tuple(tuple(c) for c in self.receptacles))
        if self.N < 2:
            raise ValueError(f"N must be at least 2, got {self.N}")
        if len(self.receptacles) != 4:
            raise ValueError(f"expected 4 receptacles, got {len(self.receptacles)}")
        if len(self.place_receptacle) != len(self.place):
            raise ValueError("place_receptacle must give one receptacle index per place object")
        if any(not 0 <= r < 4 for r in self.place_receptacle):
            raise ValueError(f"receptacle indices must be 0..3, got {self.place_receptacle}")
        for name, p in [("start", self.start), *(("item", c) for c in self.objects + self.receptacles)]:
            if len(p) != 2 or not all(0 <= v <= self.N for v in p):
                raise ValueError(f"{name} point {p} is outside the lattice 0..{self.N}")
        if self.n == 0:
            raise ValueError("a scene needs at least one object")

    @property
    def nT(self) -> int:
        """Number of toss objects."""
        return len(self.toss)

    @property
    def nP(self) -> int:
        """Number of place objects."""
        return len(self.place)

    @property
    def n(self) -> int:
        """Number of objects."""
        return len(self.toss) + len(self.place)

    @property
    def objects(self) -> tuple[Point, ...]:
        """All object centres in scene order (toss first)."""
        return self.toss + self.place

    def is_toss(self, k: int) -> bool:
        """Whether object ``k`` is a toss object."""
        return k < self.nT

    def receptacle_of(self, k: int) -> int | None:
        """Receptacle index of object ``k`` (None for a toss object)."""
        return None if k < self.nT else self.place_receptacle[k - self.nT]

    @property
    def label(self) -> str:
        """The paper's row label ``(N, n, nT)``."""
        return f"({self.N}, {self.n}, {self.nT})"


@dataclass(frozen=True)
class PaperScene:
    """A reference row of the seed paper: the scene, the published and exact seed numbers.

    ``paper_*`` are the rounded times printed in the paper; ``seed_*`` are the exact values the seed
    implementation computes (seconds).  The remaining fields are the seed's own diagnostics.
    Visit orders list object centres in the order each method picks (or tosses) them.
    """

    scene: SeedScene
    paper_baseline: float
    paper_mdp: float
    seed_baseline: float
    seed_mdp: float
    n_status: int
    vi_sweeps: int
    rollout_steps: int
    offgrid_loop_states: int
    mdp_order: tuple[Point, ...]
    baseline_order: tuple[Point, ...]

    @property
    def label(self) -> str:
        """The paper's row label ``(N, n, nT)``."""
        return self.scene.label


_ROW1 = SeedScene(
    N=20,
    start=(10, 10),
    toss=((11, 2), (8, 9), (17, 13)),
    place=((3, 5), (7, 2)),
    place_receptacle=(3, 3),
    receptacles=((15, 5), (5, 15), (12, 8), (8, 12)),
)

# Note: in this row the recycling bin and the storage box are swapped relative to row 1.
_ROW2 = SeedScene(
    N=25,
    start=(1, 9),
    toss=((24, 17), (15, 12), (18, 24)),
    place=((1, 22), (9, 21), (10, 1)),
    place_receptacle=(0, 1, 3),
    receptacles=((15, 5), (5, 15), (8, 12), (12, 8)),
)

#: The two reference rows of the seed paper, one ``PaperScene`` each, its fields in order: the scene;
#: the paper's baseline and MDP times; the seed's exact ones; the diagnostics (status count, VI
#: sweeps, rollout steps, off-grid loop states); the MDP's visit order; the baseline's.
_PAPER_ROWS = (
    (_ROW1, 250.69, 232.47, 250.69264054540312, 232.46817359701052, 64, 52, 37, 0,
     ((8, 9), (17, 13), (11, 2), (7, 2), (3, 5)),
     ((8, 9), (3, 5), (7, 2), (11, 2), (17, 13))),
    (_ROW2, 423.87, 405.65, 423.8731758056962, 405.64870885730363, 160, 111, 62, 256,
     ((10, 1), (15, 12), (24, 17), (18, 24), (9, 21), (1, 22)),
     ((10, 1), (15, 12), (9, 21), (1, 22), (24, 17), (18, 24))),
)

#: The two reference rows of the seed paper, with their published numbers and diagnostics.
PAPER_SCENES: tuple[PaperScene, ...] = tuple(PaperScene(*row) for row in _PAPER_ROWS)

"""Fleets and baskets (SPEC section 9): several robots on one floor, each carrying up to its
capacity. ``world`` (``FleetWorld``: the floor plus every robot), ``plan`` (``FleetPlan``: one
action list per robot, with ``wait`` and ``place(i)``) and ``judge`` (the one event-driven
simulator of section 9), ``baseline`` (the fleet greedy and its path layer: ``sipp``'s legs,
``repair``'s conflict repair), ``ordering``, ``route_search`` (its compiled pricer and descent) and ``refine`` (the fleet
ordering), ``exact`` (the
exact reference on tiny fleets) and ``bound`` (the makespan lower bound). This package is part
of the problem's layer, like ``tidyplan.model``: it never imports ``tidyplan.planners``. See
docs/fleets.md.
"""

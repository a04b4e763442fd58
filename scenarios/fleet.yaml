# A fleet in a furnished home (SPEC 9, docs/fleets.md): 100x100 floor with furniture, 60 objects
# (20 toss), 3 robots with baskets of 3, their legs waiting around each other (collisions: avoid).
#   tidyplan run scenarios/fleet.yaml
# prints makespan, t_sum, gap and certified gap per planner (about 25 s on a shared
# 2-core machine). The peers need their extras: add `--planner ortools` (tidyplan[ortools]) or
# `--planner pyvrp` (tidyplan[pyvrp]). benchmarks/bench_fleet.py sweeps robots and baskets.
name: fleet
grid: {size: [100, 100], cell_m: 1.0}
robot: {start: [50, 50], capacity: 3}
receptacles: {drawer: [95, 50], closet: [5, 95], recycling_bin: [50, 3], storage_box: [96, 96]}
obstacles:
  - {rect: [20, 20, 30, 24]}    # sofa
  - {rect: [60, 15, 64, 35]}    # bookshelf
  - {rect: [15, 60, 35, 62]}    # kitchen counter
  - {rect: [70, 70, 80, 78]}    # dining table
  - {rect: [40, 80, 42, 99]}    # wall with a door gap at the bottom
  - {rect: [40, 0, 42, 10]}
  - {rect: [85, 30, 99, 31]}    # wall
random: {objects: 60, toss: 20, seed: 1, episodes: 1}
fleet:
  robots: 3
  collisions: avoid
  objective: makespan
planners:
  - greedy
  - {name: ordering, budget: {seconds: 10}}

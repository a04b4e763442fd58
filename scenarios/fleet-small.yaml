# Three robots with baskets of two on a small furnished floor (SPEC 9, docs/fleets.md); their legs
# wait around each other (collisions: avoid). greedy (the fleet baseline), ordering, ortools and pyvrp run fleets.
# `tidyplan run scenarios/fleet-small.yaml` (a few seconds; `--planner ordering` adds the fleet ordering)
name: fleet-small
grid: {size: [16, 12]}
robot: {start: [1, 1], capacity: 2}
receptacles: {drawer: [15, 6], closet: [8, 11], recycling_bin: [0, 6], storage_box: [8, 0]}
obstacles: [{rect: [5, 4, 6, 7]}, {rect: [10, 3, 11, 4]}, [3, 9], [12, 9]]
random: {objects: 10, toss: 4, seed: 11, episodes: 3}
fleet:
  robots: 3
  collisions: avoid
  objective: makespan
planners: [greedy]

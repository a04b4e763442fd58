# Fleet study (SPEC 9): what do more robots and a bigger basket buy? k = 1, 2, 4 robots crossed
# with baskets of 1 and 3, on a 16x16 floor with 12 objects, 2 seeds each.
# tidyplan sweep scenarios/fleet-sweep.yaml --out fleet-sweep/
name: fleet-sweep
grid: {size: 16}              # replaced by each swept size
receptacles: [drawer, closet, recycling_bin, storage_box]
obstacles: [{rect: [5, 5, 6, 9]}]
fleet: {collisions: avoid, objective: makespan}
sweep: {size: [16], objects: [12], robots: [1, 2, 4], capacity: [1, 3], toss_fraction: 0.5, seeds: 2, seed: 0}
planners:
  - greedy

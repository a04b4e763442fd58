# Explore while tidying at scale (docs/observability.md): scenarios/explore.yaml's home doubled to
# 100x100 (walls, doors and furniture scaled by 2), 40 objects to find, sight radius 5 with
# occlusion. Each random episode is one true layout.
name: explore-large
grid: {size: [100, 100], cell_m: 1.0}
robot: {start: [10, 10]}
receptacles: {drawer: [92, 6], closet: [6, 92], recycling_bin: [52, 4], storage_box: [92, 92]}
obstacles:
  - {rect: [0, 48, 21, 49]}     # wall between the south and north rooms, doors at x 22..27 and 72..77
  - {rect: [28, 48, 71, 49]}
  - {rect: [78, 48, 99, 49]}
  - {rect: [48, 0, 49, 17]}     # wall between the south-west and south-east rooms, door at y 18..23
  - {rect: [48, 24, 49, 47]}
  - {rect: [60, 50, 61, 77]}    # wall in the north, door at y 78..83
  - {rect: [60, 84, 61, 99]}
  - {rect: [12, 24, 29, 31]}    # sofa
  - {rect: [68, 28, 81, 37]}    # dining table
  - {rect: [88, 16, 91, 41]}    # kitchen counter
  - {rect: [16, 64, 25, 85]}    # bed
  - {rect: [36, 88, 49, 91]}    # wardrobe
  - {rect: [76, 60, 89, 67]}    # desk
  - {rect: [32, 6, 39, 13]}     # armchair
random: {objects: 40, toss: 19, seed: 0, episodes: 3}
observe: {radius: 5, occlusion: true, count_known: true}
planners: [frontier, frontier_ordering, coverage, tour]

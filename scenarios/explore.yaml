# Explore while tidying (docs/observability.md): a furnished 50x50 home, 15 objects the robot must
# find, sight radius 5 with occlusion by walls, furniture and receptacles. Each random episode is
# one true layout; regret is t_total over the clairvoyant figure (everything known), minus 1.
name: explore
grid: {size: [50, 50], cell_m: 1.0}
robot: {start: [5, 5]}
receptacles: {drawer: [46, 3], closet: [3, 46], recycling_bin: [26, 2], storage_box: [46, 46]}
obstacles:
  - {rect: [0, 24, 10, 24]}     # wall between the south and north rooms, doors at x 11..13 and 36..38
  - {rect: [14, 24, 35, 24]}
  - {rect: [39, 24, 49, 24]}
  - {rect: [24, 0, 24, 8]}      # wall between the south-west and south-east rooms, door at y 9..11
  - {rect: [24, 12, 24, 23]}
  - {rect: [30, 25, 30, 38]}    # wall in the north, door at y 39..41
  - {rect: [30, 42, 30, 49]}
  - {rect: [6, 12, 14, 15]}     # sofa
  - {rect: [34, 14, 40, 18]}    # dining table
  - {rect: [44, 8, 45, 20]}     # kitchen counter
  - {rect: [8, 32, 12, 42]}     # bed
  - {rect: [18, 44, 24, 45]}    # wardrobe
  - {rect: [38, 30, 44, 33]}    # desk
  - {rect: [16, 3, 19, 6]}      # armchair
random: {objects: 15, toss: 7, seed: 0, episodes: 5}
observe: {radius: 5, occlusion: true, count_known: true}
planners: [frontier, frontier_ordering, coverage, tour, pomcp]

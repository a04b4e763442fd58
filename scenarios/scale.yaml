# Scalability past the tuned sizes (issue 20): from 100x100 with 40 objects to 1000x1000 with 1000,
# native-resolution floors included (0.05 m cells: a 25 m home is 500x500, a 50 m floor 1000x1000).
# Open floors, four receptacles drawn at random, half the objects tossed; one seed per setting
# (seeds: 3 for the worst-of-3 budget check of issue 20).
#   tidyplan sweep scenarios/scale.yaml --out scale/ --workers 1
# About 7 minutes with --workers 1 on a shared 2-core machine (docs/studies.md has the figures).
# lkh and ortools need the extras (pip install 'tidyplan[lkh,ortools]'); without them their runs
# fail with that hint and the rest of the study goes on.
name: scale
grid: {size: 10, cell_m: 1.0}  # replaced by each setting's size (and cell_m where it gives one)
receptacles: [drawer, closet, recycling_bin, storage_box]
sweep:
  settings:
    - {size: 100, objects: 40}
    - {size: 200, objects: 150}
    - {size: 300, objects: 300}
    - {size: 500, objects: 500, cell_m: 0.05}
    - {size: 400, objects: 1000}
    - {size: 1000, objects: 40, cell_m: 0.05}
    - {size: 1000, objects: 1000, cell_m: 0.05}
  toss_fraction: 0.5
  seeds: 1
  seed: 1
planners:
  - greedy
  - {name: ordering, budgets: [{seconds: 2}, {seconds: 10}]}
  - {name: lkh, budget: {seconds: 10}}
  - {name: ortools, budget: {seconds: 10}}

# A small living room: 12x12, furniture, five objects. Small enough for exact value iteration;
# the nearest-object baseline is 47% slower than the optimum here (196.97 s against 133.98 s:
# the optimum is 32% faster), as `tidyplan run scenarios/small.yaml` shows.
name: small
grid: {size: 12, cell_m: 1.0}
robot: {start: [1, 1]}
receptacles: {drawer: [11, 6], closet: [0, 11], recycling_bin: [6, 0], storage_box: [11, 11]}
obstacles:
  - {rect: [4, 4, 6, 5]}      # sofa
  - {rect: [8, 8, 9, 9]}      # table
objects:
  - {at: [1, 4], primitive: toss, receptacle: recycling_bin, name: can}
  - {at: [10, 4], primitive: toss, receptacle: closet, name: ball}
  - {at: [0, 2], primitive: place, receptacle: recycling_bin, name: box}
  - {at: [7, 4], primitive: place, receptacle: storage_box, name: toy}
  - {at: [1, 5], primitive: place, receptacle: recycling_bin, name: bottle}
planners: [greedy, vi, rtdp, ordering, mcts]

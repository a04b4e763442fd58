# A small apartment from a robot's own map (scenarios/maps/home.yaml, a ROS map_server map that
# scenarios/maps/make_home.py draws): positions in metres in the map frame, 0.1 m cells, the
# robot's radius inflated (docs/maps.md).
name: home
grid: {map: maps/home.yaml, cell_m: 0.1, inflate_m: 0.1}
robot: {start: {m: [3.0, 3.6]}, v_peak: 0.45}
receptacles:
  toy_box: {m: [0.5, 3.5]}
  shelf: {m: [5.6, 0.4]}
  sink: {m: [8.8, 0.4]}
  laundry: {m: [4.6, 6.8]}
  shoe_rack: {m: [5.5, 7.6]}
  bin: {m: [8.9, 3.6]}
objects:
  - {at: {m: [1.5, 2.5]}, primitive: toss, receptacle: toy_box, name: ball}
  - {at: {m: [4.2, 1.0]}, primitive: place, receptacle: shelf, name: book}
  - {at: {m: [7.5, 1.5]}, primitive: place, receptacle: sink, name: cup}
  - {at: {m: [8.0, 3.0]}, primitive: toss, receptacle: bin, name: can}
  - {at: {m: [3.0, 6.5]}, primitive: toss, receptacle: laundry, name: sock}
  - {at: {m: [1.2, 5.5]}, primitive: toss, receptacle: laundry, name: shirt}
  - {at: {m: [8.0, 5.0]}, primitive: toss, receptacle: laundry, name: towel}
  - {at: {m: [6.0, 6.0]}, primitive: place, receptacle: shoe_rack, name: shoe}
planners:
  - greedy
  - {name: ordering, budget: {seconds: 2}}

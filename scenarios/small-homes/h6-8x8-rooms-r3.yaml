# 8x8, three rooms with doors, sight radius 3 with occlusion, one toss object.
name: h6-8x8-rooms-r3
grid: {size: [8, 8]}
robot: {start: [0, 0]}
receptacles: {recycling_bin: [7, 7]}
obstacles: [{rect: [4, 0, 4, 2]}, {rect: [4, 4, 4, 7]}, {rect: [0, 4, 2, 4]}]
random: {objects: 1, toss: 1, seed: 0, episodes: 20}
observe: {radius: 3, occlusion: true, count_known: true}
planners: [frontier, tour, pomcp, {name: po_vi, toss: 1}]

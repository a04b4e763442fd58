# 7x7, two rooms joined by a door, sight radius 2 with occlusion, one toss and one place object.
name: h5-7x7-rooms-r2
grid: {size: [7, 7]}
robot: {start: [0, 0]}
receptacles: {drawer: [6, 6]}
obstacles: [{rect: [3, 0, 3, 2]}, {rect: [3, 4, 3, 6]}, [1, 5], [5, 1]]
random: {objects: 2, toss: 1, seed: 0, episodes: 20}
observe: {radius: 2, occlusion: true, count_known: true}
planners: [frontier, tour, pomcp, {name: po_vi, toss: 1}]

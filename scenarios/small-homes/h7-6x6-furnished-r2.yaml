# 6x6 furnished (a sofa and a shelf), sight radius 2 with occlusion, three toss objects.
name: h7-6x6-furnished-r2
grid: {size: [6, 6]}
robot: {start: [0, 0]}
receptacles: {recycling_bin: [5, 0]}
obstacles: [{rect: [2, 2, 4, 2]}, {rect: [0, 4, 1, 4]}, {rect: [4, 4, 4, 5]}]
random: {objects: 3, toss: 3, seed: 0, episodes: 20}
observe: {radius: 2, occlusion: true, count_known: true}
planners: [frontier, tour, pomcp, {name: po_vi, toss: 3}]

# 6x6 with a table in the middle (it occludes), sight radius 2, two toss objects.
name: h3-6x6-table-r2
grid: {size: [6, 6]}
robot: {start: [0, 0]}
receptacles: {recycling_bin: [5, 5]}
obstacles: [{rect: [2, 2, 3, 3]}]
random: {objects: 2, toss: 2, seed: 0, episodes: 20}
observe: {radius: 2, occlusion: true, count_known: true}
planners: [frontier, tour, pomcp, {name: po_vi, toss: 2}]

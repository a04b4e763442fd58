# Issue 23's second tiny home: 6x4 with a wall, sight radius 2, one toss and one place object.
name: h2-6x4-wall-r2
grid: {size: [6, 4]}
robot: {start: [0, 0]}
receptacles: {drawer: [5, 0]}
obstacles: [{rect: [3, 0, 3, 2]}]
random: {objects: 2, toss: 1, seed: 0, episodes: 20}
observe: {radius: 2, occlusion: true, count_known: true}
planners: [frontier, tour, pomcp, {name: po_vi, toss: 1}]

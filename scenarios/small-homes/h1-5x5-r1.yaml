# Issue 23's first tiny home: 5x5, sight radius 1, two toss objects (docs/observability.md, "The optimum").
name: h1-5x5-r1
grid: {size: [5, 5]}
robot: {start: [0, 0]}
receptacles: {recycling_bin: [4, 4]}
random: {objects: 2, toss: 2, seed: 0, episodes: 20}
observe: {radius: 1, occlusion: true, count_known: true}
planners: [frontier, tour, pomcp, {name: po_vi, toss: 2}]

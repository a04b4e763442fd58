# 6x6 open floor, sight radius 1 without occlusion, one place object and two receptacles.
name: h4-6x6-open-r1
grid: {size: [6, 6]}
robot: {start: [2, 2]}
receptacles: {drawer: [0, 5], closet: [5, 0]}
random: {objects: 1, toss: 0, seed: 0, episodes: 20}
observe: {radius: 1, occlusion: false, count_known: true}
planners: [frontier, tour, pomcp, {name: po_vi, toss: 0}]

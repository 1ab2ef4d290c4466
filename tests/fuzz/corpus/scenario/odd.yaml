version: 1
name: x
world: {walls: [{from: [0,0], to: [5,0]}], furniture: [{kind: d, min: [1,1], max: [0,0]}]}
robot: {path: {closed: false, waypoints: [[1,1],[1,1],[2,2]]}, start: {x: 1}}

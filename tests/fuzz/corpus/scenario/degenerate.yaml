version: 1
name: x
world: {walls: [{from: [0,0], to: [0,0]}]}
robot: {path: {waypoints: [[1,1]]}}

# A straight corridor, 20 m x 2 m, driven end to end. Small and fast, for tests.
version: 1
name: corridor
seed: 1

world:
  walls:
    - {from: [0, 0], to: [20, 0], material: plaster}
    - {from: [20, 0], to: [20, 2], material: wood}
    - {from: [20, 2], to: [0, 2], material: plaster}
    - {from: [0, 2], to: [0, 0], material: wood}

robot:
  path:
    closed: false
    waypoints: [[1, 1], [19, 1]]
  limits:
    max_speed_m_s: 0.6

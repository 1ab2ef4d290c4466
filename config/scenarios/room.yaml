# One furnished room, 6 m x 5 m, with the robot driving a loop around the
# desk. Small and fast, for tests.
version: 1
name: room
seed: 1

world:
  walls:
    - {from: [0, 0], to: [6, 0], height_m: 2.5, material: plaster}
    - {from: [6, 0], to: [6, 5], height_m: 2.5, material: plaster}
    - {from: [6, 5], to: [0, 5], height_m: 2.5, material: glass}
    - {from: [0, 5], to: [0, 0], height_m: 2.5, material: plaster}
  furniture:
    - {kind: desk, min: [2.4, 2.0], max: [3.6, 2.8], height_m: 0.75, material: wood}
    - {kind: cabinet, min: [5.2, 0.2], max: [5.8, 1.4], height_m: 1.9, material: metal}

robot:
  path:
    closed: true
    laps: 2
    waypoints: [[1.2, 1.2], [4.6, 1.2], [4.6, 3.8], [1.2, 3.8]]
  limits:
    max_speed_m_s: 0.5
    max_yaw_rate_rad_s: 1.0
    max_acceleration_m_s2: 0.5
    lookahead_m: 0.6

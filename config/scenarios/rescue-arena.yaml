# rescue-arena: a RoboCup Rescue style maze in a hall. Plywood walls 1.2 m
# high make four lanes 2.4 m wide; the robot drives them as a serpentine
# (an open path, about 46 m). Victims lie along walls, sit in a victim box
# and in a corner, stand behind a crate; hazmat signs hang on the walls at
# 0.8 m; a heater and a work light are the decoys.
version: 1
name: rescue-arena
seed: 11

world:
  floor: concrete
  ceiling: {height_m: 5.0, material: concrete}
  ambient_c: 18
  lighting:
    default_level: 0.6
    areas:
      - {min: [0, 7.2], max: [12, 9.6], level: 0.25}   # the last lane: work lights only
  walls:
    # The hall around the arena.
    - {from: [-3, -3], to: [15, -3], height_m: 5.0, material: concrete}
    - {from: [15, -3], to: [15, 12.6], height_m: 5.0, material: concrete}
    - {from: [15, 12.6], to: [-3, 12.6], height_m: 5.0, material: concrete}
    - {from: [-3, 12.6], to: [-3, -3], height_m: 5.0, material: concrete}
    # The arena's outside walls.
    - {from: [0, 0], to: [12, 0], height_m: 1.2, material: plywood}
    - {from: [12, 0], to: [12, 9.6], height_m: 1.2, material: plywood}
    - {from: [12, 9.6], to: [0, 9.6], height_m: 1.2, material: plywood}
    - {from: [0, 9.6], to: [0, 0], height_m: 1.2, material: plywood}
    # The maze: three walls, each open at one end.
    - {from: [0, 2.4], to: [9.6, 2.4], height_m: 1.2, material: plywood}
    - {from: [2.4, 4.8], to: [12, 4.8], height_m: 1.2, material: plywood}
    - {from: [0, 7.2], to: [9.6, 7.2], height_m: 1.2, material: plywood}
  furniture:
    # A victim box against the west wall, open to the east.
    - {kind: victim_box, min: [0, 2.5], max: [1.0, 2.56], height_m: 0.8, material: plywood}
    - {kind: victim_box, min: [0, 3.44], max: [1.0, 3.5], height_m: 0.8, material: plywood}
    # A crate in the third lane.
    - {kind: crate, min: [5.5, 5.0], max: [6.1, 5.6], height_m: 1.0, material: plywood}
    - {kind: crate, min: [8.8, 8.9], max: [9.6, 9.5], height_m: 0.6, material: wood}

robot:
  path:
    closed: false
    waypoints: [[1.2, 1.2], [10.8, 1.2], [10.8, 3.6], [1.6, 3.6], [1.6, 6.0], [10.8, 6.0], [10.8, 8.4], [1.2, 8.4]]
  limits:
    max_speed_m_s: 0.4
    max_yaw_rate_rad_s: 0.8
    max_acceleration_m_s2: 0.4
    lookahead_m: 0.6
  base:
    floor_roughness_deg: 1.5

victims:
  - {id: victim1, position: [6.0, 0.35], heading_deg: 0, posture: lying, height_m: 1.70,
     clothing: {upper: [170, 40, 40], lower: [40, 40, 60]}}
  - {id: victim2, position: [0.35, 3.0], heading_deg: 0, posture: sitting, height_m: 1.2, build: slim,
     clothing: {upper: [240, 200, 40], lower: [40, 70, 140], texture: striped}, skin: [230, 185, 150]}
  - {id: victim3, position: [6.4, 5.3], heading_deg: 180, posture: standing, height_m: 1.75,
     clothing: {upper: [30, 90, 40], lower: [30, 30, 30]}, skin: [150, 105, 80]}
  - {id: victim4, position: [11.5, 9.1], heading_deg: 180, posture: sitting, height_m: 1.65,
     clothing: {upper: [200, 200, 200], lower: [90, 60, 40], texture: checked}}
  - {id: victim5, position: [4.0, 9.25], heading_deg: 180, posture: lying, height_m: 1.80, build: heavy,
     clothing: {upper: [40, 40, 120], lower: [50, 50, 50]}, skin_c: 31, clothing_c: 26}

heat_sources:
  - {kind: heater, position: [6.0, 4.65], size_m: [0.6, 0.2, 0.5], heading_deg: -90, surface_c: 70}
  - {kind: lamp, position: [2.0, 7.0], elevation_m: 1.0, size_m: [0.25, 0.25, 0.2], surface_c: 80}

hazmat_signs:
  - {class: explosive, position: [12.0, 1.2], height_m: 0.8, size_m: 0.25, facing_deg: 180}
  - {class: corrosive, position: [5.0, 2.4], height_m: 0.8, size_m: 0.25, facing_deg: -90}
  - {class: radioactive, position: [0.0, 4.2], height_m: 0.8, size_m: 0.25, facing_deg: 0}
  - {class: organic_peroxide, position: [8.0, 4.8], height_m: 0.8, size_m: 0.25, facing_deg: 90}
  - {class: poison, position: [12.0, 6.0], height_m: 0.8, size_m: 0.25, facing_deg: 180}
  - {class: dangerous_when_wet, position: [0.0, 8.4], height_m: 0.8, size_m: 0.25, facing_deg: 0}

visual_decoys:
  posters:
    - {position: [9.0, 7.2], height_m: 0.7, width_m: 0.35, aspect: 1.4, facing_deg: -90}

# office-loop: the paper's setting. One office floor, 36 m x 30 m: a ring of
# corridors around an open-plan core, offices to the south and north, windows
# with radiators under them on the east and west sides. The robot drives a
# closed loop of about 120 m along the corridors, with a detour through the
# core. Ten victims (standing, sitting on the floor, lying; four of them
# partly hidden by a desk, a cabinet, a door frame or a doorway), seven heat
# sources that are not people, nine hazmat signs of nine classes and two
# visual decoys (a poster of a person and a mannequin).
version: 1
name: office-loop
seed: 7

world:
  floor: tiles
  ceiling: {height_m: 2.7, material: plaster}
  ambient_c: 21
  lighting:
    default_level: 0.8
    areas:
      - {min: [6.4, 6.4], max: [37.6, 23.6], level: 1.0}    # the core, well lit
      - {min: [37.6, 4.0], max: [40.0, 26.0], level: 1.2}   # east corridor, daylight
      - {min: [4.0, 10.5], max: [6.4, 26.0], level: 0.2}    # west corridor, lights out
      - {min: [4.0, 26.0], max: [40.0, 30.0], level: 0.45}  # north offices
  walls:
    # The building's outside: windows (glass, floor to ceiling) on the east and west.
    - {from: [4, 0], to: [40, 0], height_m: 2.7}
    - {from: [40, 0], to: [40, 8], height_m: 2.7}
    - {from: [40, 8], to: [40, 10], height_m: 2.7, material: glass}
    - {from: [40, 10], to: [40, 14], height_m: 2.7}
    - {from: [40, 14], to: [40, 16], height_m: 2.7, material: glass}
    - {from: [40, 16], to: [40, 20], height_m: 2.7}
    - {from: [40, 20], to: [40, 22], height_m: 2.7, material: glass}
    - {from: [40, 22], to: [40, 30], height_m: 2.7}
    - {from: [40, 30], to: [4, 30], height_m: 2.7}
    - {from: [4, 30], to: [4, 22], height_m: 2.7}
    - {from: [4, 22], to: [4, 20], height_m: 2.7, material: glass}
    - {from: [4, 20], to: [4, 10], height_m: 2.7}
    - {from: [4, 10], to: [4, 8], height_m: 2.7, material: glass}
    - {from: [4, 8], to: [4, 0], height_m: 2.7}
    # Corridor walls to the south and north offices, with their doors.
    - from: [4, 4]
      to: [40, 4]
      height_m: 2.7
      openings: [{at_m: 5.0, width_m: 1.0}, {at_m: 21.2, width_m: 1.2}, {at_m: 31.5, width_m: 1.0}]
    - from: [4, 26]
      to: [40, 26]
      height_m: 2.7
      openings: [{at_m: 5.0, width_m: 1.0}, {at_m: 24.9, width_m: 1.2}, {at_m: 32.0, width_m: 1.0}]
    # Partitions between the offices.
    - {from: [14, 0], to: [14, 4], height_m: 2.7}
    - {from: [22, 0], to: [22, 4], height_m: 2.7}
    - {from: [30, 0], to: [30, 4], height_m: 2.7}
    - {from: [14, 26], to: [14, 30], height_m: 2.7}
    - {from: [24, 26], to: [24, 30], height_m: 2.7}
    - {from: [32, 26], to: [32, 30], height_m: 2.7}
    # The core's walls; the two wide doors on the south side carry the detour.
    - from: [6.4, 6.4]
      to: [37.6, 6.4]
      height_m: 2.7
      openings: [{at_m: 6.8, width_m: 1.4}, {at_m: 15.0, width_m: 1.4}]
    - from: [37.6, 6.4]
      to: [37.6, 23.6]
      height_m: 2.7
      openings: [{at_m: 6.1, width_m: 1.0}]
    - from: [37.6, 23.6]
      to: [6.4, 23.6]
      height_m: 2.7
      openings: [{at_m: 16.4, width_m: 1.2}]
    - from: [6.4, 23.6]
      to: [6.4, 6.4]
      height_m: 2.7
      openings: [{at_m: 5.6, width_m: 1.0}]
  furniture:
    # The open-plan core.
    - {kind: desk, min: [16.0, 8.4], max: [17.6, 9.2], height_m: 0.75, material: wood}
    - {kind: desk, min: [19.0, 8.4], max: [20.6, 9.2], height_m: 0.75, material: wood}
    - {kind: desk, min: [23.0, 11.0], max: [23.8, 12.6], height_m: 0.75, material: wood}
    - {kind: desk, min: [26.0, 15.0], max: [27.6, 15.8], height_m: 0.75, material: wood}
    - {kind: cabinet, min: [8.0, 20.0], max: [9.2, 23.0], height_m: 1.9, material: metal}
    - {kind: shelf, min: [28.0, 22.9], max: [31.0, 23.5], height_m: 1.8, material: wood}
    - {kind: cabinet, min: [33.0, 7.0], max: [34.2, 7.6], height_m: 1.3, material: metal}
    # Corridors.
    - {kind: cabinet, min: [12.0, 23.6], max: [12.6, 24.1], height_m: 1.9, material: metal}
    - {kind: table, min: [34.0, 25.4], max: [35.2, 26.0], height_m: 0.9, material: wood}
    # Offices.
    - {kind: desk, min: [23.0, 0.3], max: [24.6, 1.1], height_m: 0.75, material: wood}
    - {kind: desk, min: [6.0, 0.3], max: [7.6, 1.1], height_m: 0.75, material: wood}
    - {kind: cabinet, min: [28.8, 28.8], max: [29.8, 29.7], height_m: 1.9, material: metal}

robot:
  path:
    closed: true
    laps: 1
    waypoints: [[5.2, 5.2], [13.9, 5.2], [13.9, 12.2], [22.1, 12.2], [22.1, 5.2],
                [38.8, 5.2], [38.8, 24.8], [5.2, 24.8]]
  limits:
    max_speed_m_s: 0.6
    max_yaw_rate_rad_s: 0.8
    max_acceleration_m_s2: 0.5
    lookahead_m: 0.7
  base:
    wheel_radius_m: 0.1
    track_width_m: 0.5
    ticks_per_revolution: 4096
    slip: 0.01
    floor_roughness_deg: 0.5

victims:
  - {id: victim1, position: [20.0, 13.6], heading_deg: 180, posture: standing, height_m: 1.78,
     clothing: {upper: [40, 70, 150], lower: [35, 35, 45]}, skin: [224, 172, 140]}
  - {id: victim2, position: [30.0, 6.05], heading_deg: 0, posture: sitting, height_m: 1.70, build: heavy,
     clothing: {upper: [180, 40, 40], lower: [60, 60, 80], texture: striped}, skin: [190, 140, 110]}
  - {id: victim3, position: [26.2, 2.2], heading_deg: 0, posture: lying, height_m: 1.65, build: slim,
     clothing: {upper: [230, 230, 220], lower: [90, 70, 50]}, skin: [240, 200, 170], skin_c: 32}
  - {id: victim4, position: [24.5, 11.8], heading_deg: 180, posture: standing, height_m: 1.72,
     clothing: {upper: [90, 130, 60], lower: [30, 30, 30], texture: checked}, skin: [140, 100, 75]}
  - {id: victim5, position: [39.5, 12.0], heading_deg: 90, posture: sitting, height_m: 1.80,
     clothing: {upper: [200, 170, 50], lower: [40, 50, 90]}, skin: [210, 160, 125]}
  - {id: victim6, position: [20.0, 25.6], heading_deg: 180, posture: lying, height_m: 1.75, build: heavy,
     clothing: {upper: [60, 60, 60], lower: [20, 30, 60]}, skin: [120, 85, 60], clothing_c: 27}
  - {id: victim7, position: [29.5, 26.3], heading_deg: -90, posture: standing, height_m: 1.60, build: slim,
     clothing: {upper: [200, 90, 150], lower: [50, 40, 40]}, skin: [235, 190, 160]}
  - {id: victim8, position: [11.5, 23.95], heading_deg: 0, posture: standing, height_m: 1.85,
     clothing: {upper: [20, 20, 25], lower: [60, 50, 40]}, skin: [200, 150, 120]}
  - {id: victim9, position: [4.6, 18.0], heading_deg: -90, posture: sitting, height_m: 1.68,
     clothing: {upper: [120, 160, 200], lower: [30, 30, 40], texture: striped}, skin: [225, 180, 150]}
  - {id: victim10, position: [15.8, 10.0], heading_deg: 0, posture: lying, height_m: 1.70,
     clothing: {upper: [240, 120, 30], lower: [40, 40, 40]}, skin: [215, 165, 130], skin_c: 35}

heat_sources:
  - {kind: radiator, position: [39.88, 9.0], elevation_m: 0.15, size_m: [1.4, 0.1, 0.6], heading_deg: 180, surface_c: 55}
  - {kind: radiator, position: [39.88, 21.0], elevation_m: 0.15, size_m: [1.4, 0.1, 0.6], heading_deg: 180, surface_c: 52}
  - {kind: radiator, position: [4.12, 9.0], elevation_m: 0.15, size_m: [1.4, 0.1, 0.6], heading_deg: 0, surface_c: 50}
  - {kind: computer, position: [17.85, 8.8], size_m: [0.2, 0.45, 0.45], heading_deg: 90, surface_c: 37}
  - {kind: monitor, position: [16.8, 8.65], elevation_m: 0.75, size_m: [0.55, 0.05, 0.35], heading_deg: 90, surface_c: 35}
  - {kind: coffee_machine, position: [34.6, 25.75], elevation_m: 0.9, size_m: [0.3, 0.35, 0.4], heading_deg: -90, surface_c: 72}
  - {kind: lamp, position: [21.5, 14.5], elevation_m: 1.4, size_m: [0.3, 0.3, 0.25], surface_c: 60}
  - {kind: heater, position: [12.0, 4.3], size_m: [0.6, 0.2, 0.5], heading_deg: 90, surface_c: 65}

hazmat_signs:
  - {class: explosive, position: [40.0, 5.0], height_m: 1.4, facing_deg: 180}
  - {class: flammable_liquid, position: [18.0, 6.4], height_m: 1.5, facing_deg: -90}
  - {class: corrosive, position: [33.0, 4.0], height_m: 1.5, facing_deg: 90}
  - {class: radioactive, position: [38.8, 26.0], height_m: 1.4, facing_deg: -90}
  - {class: oxidizer, position: [37.6, 17.0], height_m: 1.5, facing_deg: 0}
  - {class: flammable_gas, position: [4.0, 24.8], height_m: 1.4, facing_deg: 0}
  - {class: inhalation_hazard, position: [24.0, 26.0], height_m: 1.5, facing_deg: -90}
  - {class: non_flammable_gas, position: [5.2, 4.0], height_m: 1.4, facing_deg: 90}
  - {class: flammable_solid, position: [6.4, 12.0], height_m: 1.5, facing_deg: 180}

visual_decoys:
  posters:
    - {position: [22.0, 4.0], height_m: 1.4, width_m: 0.6, aspect: 1.5, facing_deg: 90}
  mannequins:
    - {position: [16.5, 13.8], heading_deg: -90, posture: standing, height_m: 1.80,
       clothing: {upper: [150, 150, 150], lower: [150, 150, 150]}}

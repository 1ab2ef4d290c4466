# dev-ward: the world model's development scenario. Every setting of the
# world model and its feed that was chosen by looking at results was chosen
# here, never on office-loop or rescue-arena, which are kept for evaluation.
# A hospital ward, 26 m x 14 m: a corridor ring around a nurses' block, four
# patient rooms to the north, a day room to the south-east. Seven victims
# (standing, sitting, lying in a bed's shadow or on the floor), five heat
# sources that are not people, a poster and a mannequin, three hazmat signs.
version: 1
name: dev-ward
seed: 11

world:
  floor: tiles
  ceiling: {height_m: 2.8, material: plaster}
  ambient_c: 22
  lighting:
    default_level: 0.9
    areas:
      - {min: [2.0, 2.0], max: [28.0, 4.6], level: 1.1}
      - {min: [2.0, 11.4], max: [28.0, 16.0], level: 0.5}
  walls:
    - {from: [2, 2], to: [28, 2], height_m: 2.8}
    - {from: [28, 2], to: [28, 16], height_m: 2.8}
    - {from: [28, 16], to: [2, 16], height_m: 2.8}
    - {from: [2, 16], to: [2, 2], height_m: 2.8}
    # The nurses' block in the middle, with one door.
    - from: [5.0, 5.0]
      to: [25.0, 5.0]
      height_m: 2.8
      openings: [{at_m: 9.0, width_m: 1.2}]
    - {from: [25.0, 5.0], to: [25.0, 10.8], height_m: 2.8}
    - {from: [25.0, 10.8], to: [5.0, 10.8], height_m: 2.8}
    - {from: [5.0, 10.8], to: [5.0, 5.0], height_m: 2.8}
    # The patient rooms' walls, north of the ring, open to the corridor.
    - {from: [8.0, 13.4], to: [8.0, 16.0], height_m: 2.8}
    - {from: [14.0, 13.4], to: [14.0, 16.0], height_m: 2.8}
    - {from: [20.0, 13.4], to: [20.0, 16.0], height_m: 2.8}
  furniture:
    - {kind: bed, min: [3.0, 14.6], max: [5.0, 15.6], height_m: 0.6, material: metal}
    - {kind: bed, min: [15.0, 14.6], max: [17.0, 15.6], height_m: 0.6, material: metal}
    - {kind: cabinet, min: [21.0, 15.4], max: [22.0, 15.9], height_m: 1.2, material: wood}
    - {kind: desk, min: [11.0, 6.0], max: [13.0, 6.8], height_m: 0.75, material: wood}
    - {kind: table, min: [26.4, 2.4], max: [27.6, 3.4], height_m: 0.8, material: wood}

robot:
  path:
    closed: true
    laps: 1
    waypoints: [[3.5, 3.5], [26.5, 3.5], [26.5, 12.2], [3.5, 12.2]]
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
  - {id: victim1, position: [10.0, 2.6], heading_deg: 90, posture: sitting, height_m: 1.72,
     clothing: {upper: [70, 110, 160], lower: [40, 40, 50]}, skin: [210, 165, 130]}
  - {id: victim2, position: [18.5, 4.3], heading_deg: -90, posture: standing, height_m: 1.80,
     clothing: {upper: [160, 40, 60], lower: [30, 30, 40], texture: checked}, skin: [150, 105, 80]}
  - {id: victim3, position: [27.3, 8.0], heading_deg: 180, posture: lying, height_m: 1.68, build: slim,
     clothing: {upper: [220, 220, 210], lower: [80, 60, 50]}, skin: [235, 195, 165], skin_c: 33}
  - {id: victim4, position: [11.0, 15.0], heading_deg: -90, posture: standing, height_m: 1.66,
     clothing: {upper: [90, 150, 90], lower: [50, 40, 30]}, skin: [200, 150, 115]}
  - {id: victim5, position: [17.6, 14.2], heading_deg: 180, posture: lying, height_m: 1.75, build: heavy,
     clothing: {upper: [60, 60, 70], lower: [30, 30, 60]}, skin: [125, 90, 65], clothing_c: 28}
  - {id: victim6, position: [24.0, 14.8], heading_deg: -90, posture: sitting, height_m: 1.70,
     clothing: {upper: [200, 160, 60], lower: [40, 50, 80], texture: striped}, skin: [220, 175, 140]}
  - {id: victim7, position: [2.7, 8.0], heading_deg: 0, posture: standing, height_m: 1.84,
     clothing: {upper: [25, 25, 30], lower: [70, 60, 50]}, skin: [205, 155, 120]}

heat_sources:
  - {kind: radiator, position: [27.88, 12.5], elevation_m: 0.15, size_m: [1.2, 0.1, 0.6], heading_deg: 180, surface_c: 54}
  - {kind: radiator, position: [2.12, 4.0], elevation_m: 0.15, size_m: [1.2, 0.1, 0.6], heading_deg: 0, surface_c: 49}
  - {kind: computer, position: [12.5, 6.9], size_m: [0.2, 0.45, 0.45], heading_deg: 90, surface_c: 38}
  - {kind: coffee_machine, position: [27.0, 2.9], elevation_m: 0.8, size_m: [0.3, 0.35, 0.4], heading_deg: 90, surface_c: 70}
  - {kind: heater, position: [9.0, 15.6], size_m: [0.6, 0.2, 0.5], heading_deg: -90, surface_c: 62}

hazmat_signs:
  - {class: radioactive, position: [15.0, 5.0], height_m: 1.5, facing_deg: -90}
  - {class: corrosive, position: [28.0, 6.0], height_m: 1.4, facing_deg: 180}
  - {class: oxidizer, position: [5.0, 16.0], height_m: 1.5, facing_deg: -90}

visual_decoys:
  posters:
    - {position: [22.0, 5.0], height_m: 1.4, width_m: 0.6, aspect: 1.5, facing_deg: -90}
  mannequins:
    - {position: [6.5, 11.6], heading_deg: 180, posture: standing, height_m: 1.78,
       clothing: {upper: [150, 150, 150], lower: [150, 150, 150]}}

# The "room" scenario with sensor faults injected: every key of
# sensors.<device>.faults in use. Run it with config/sim-room-faults.yaml;
# `usarctl status` shows each fault while it is active, the log records each
# one when it begins and ends, and the end-of-mission line lists them.
#   mode: off | stuck | garbage | slow | delayed | intermittent
#   at_s: start [s of mission time], or per_hour: mean rate of random faults
#   duration_s: how long each lasts
#   delay_s (delayed), slow_factor (slow), drop_probability (intermittent)
version: 1
name: room-faults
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

sensors:
  laser:
    faults:
      - {mode: off, at_s: 6, duration_s: 3}             # unplugged for 3 s: stalled, SLAM dead-reckons
      - {mode: intermittent, at_s: 14, duration_s: 4, drop_probability: 0.5}
  visual_camera:
    faults:
      - {mode: delayed, at_s: 10, duration_s: 5, delay_s: 0.3}
  thermal_camera:
    faults:
      - {mode: garbage, at_s: 4, duration_s: 2}          # corrupt frames: counted as errors, dropped
  imu:
    faults:
      - {mode: slow, per_hour: 120, duration_s: 2, slow_factor: 4}   # at random, seeded
  wheel_encoders:
    faults:
      - {mode: stuck, at_s: 20, duration_s: 1}           # the same ticks again: the robot seems to stop

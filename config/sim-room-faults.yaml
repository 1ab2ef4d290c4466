# usard on "room" with sensor faults injected (config/scenarios/room-faults.yaml): two laps
# around a desk while devices fail and recover; see the scenario for the fault keys.
version: 1
mode: sim
log_level: info
# Every sensor's mount and model (relative to this file): the laser's offset
# for SLAM, the cameras for the world model and the simulator's renders.
robot_description: robot-description.yaml

simulation:
  scenario: scenarios/room-faults.yaml
  seed: 42
  speed: 1.0             # 1 = real time, 0 = as fast as possible (still deterministic)
  duration_s: 30         # simulated mission length; 0 = run until stopped
  at_mission_end: exit   # exit | keep-running (serve status until Ctrl-C)

outputs:
  directory: usard-out   # relative to the working directory
  trajectory_rate_hz: 10

status:
  socket: ""             # empty: <outputs>/usard.sock (or $RUNTIME_DIRECTORY/usard.sock)
  max_clients: 64
  max_request_bytes: 4096

detection:
  thermal:
    min_celsius: 28
    max_celsius: 40
    min_area_px: 4

fusion:
  snapshot_rate_hz: 20
  wheel_noise_per_m: 0.02

# The SLAM front end and the robot-state EKF; the laser sits 0.2 m ahead
# of the robot's centre (the scenario default).
slam:
  enabled: true
  resolution_m: 0.05
  levels: 3

devices:
  laser:
    backend: sim
    id: laser0
    rate_hz: 40
    beams: 1081
    fov_deg: 270
    range_min_m: 0.1
    range_max_m: 30
    range_noise_m: 0.01
    queue: 16
  visual_camera:
    backend: sim
    id: camera0
    rate_hz: 15
    width: 640
    height: 480
    queue: 2
  thermal_camera:
    backend: sim
    id: thermal0
    rate_hz: 8.7
    width: 160
    height: 120
    queue: 2
  imu:
    backend: sim
    id: imu0
    rate_hz: 100
    queue: 128
  wheel_encoders:
    backend: sim
    id: wheels0
    rate_hz: 50
    wheel_radius_m: 0.1
    track_width_m: 0.5
    ticks_per_revolution: 4096
    slip_noise: 0.01
    queue: 64

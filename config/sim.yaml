# usard: the default simulated run. Every device is simulated; the run uses
# simulated time and ends by itself after the mission.
version: 1
mode: sim
log_level: info
# Every sensor's mount and model (relative to this file): the laser's offset
# for SLAM, the cameras for the world model and the simulator's renders.
robot_description: robot-description.yaml

simulation:
  scenario: scenarios/office-loop.yaml   # relative to this file; or builtin:circle-room
  seed: 42
  speed: 1.0             # 1 = real time, 0 = as fast as possible (still deterministic)
  duration_s: 225        # simulated mission length (the loop takes about 215 s); 0 = run until stopped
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
  # HOG+SVM people detector on the visual camera (OpenCV's 64x128 model, or
  # a usar-train-hog model file). backend: cpu, cuda, or auto (CUDA where a
  # device is present; the CPU, with the reason logged, where not).
  people:
    enabled: true
    backend: auto
    model: default
    threads: 1
    max_rate_hz: 5
    window_stride_px: 8
    scale_step: 1.05
    hit_threshold: 0
    nms_iou: 0.5

fusion:
  snapshot_rate_hz: 20
  wheel_noise_per_m: 0.02
  # The robot-state EKF's noise model: one wheel-odometry velocity sample,
  # and the compass's heading error near iron and steel (a Gauss-Markov
  # process). NEES on the simulator's streams checks these (unit_daemon
  # FusionNees).
  wheel_speed_sigma_m_s: 0.05
  wheel_yaw_rate_sigma_rad_s: 0.05
  compass_bias_deg: 0.5
  compass_bias_time_s: 5

# The SLAM front end and the robot-state EKF. The laser sits 0.2 m ahead of
# the robot's centre in the office-loop scenario.
slam:
  enabled: true
  resolution_m: 0.05
  levels: 3
  update_distance_m: 0.4
  update_angle_deg: 51.6
  min_match_score: 0.45
  # mapping: build the map; localization: track on a saved map (map_file,
  # a map_server map.yaml, relative to this file) from start_position and
  # start_yaw_deg, and report "lost" when the scans stop fitting it.
  mode: mapping
  # Submaps and loop closure in their own thread (mapping only).
  loop_closure: true
  submap_scans: 10
  # The front end matches against its own map of 2 x matching_scans scans
  # (0: against the older active submap).
  matching_scans: 0
  optimize_every_n_nodes: 30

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
    queue: 32            # scans: 0.8 s of laser while fusion starts (it waits for the first detections)
  visual_camera:
    backend: sim
    id: camera0
    rate_hz: 15
    width: 640
    height: 480
    queue: 4             # frames; the oldest is dropped (and counted) when full. The detection
                         # stage takes frames in time order with the thermal camera's (8.7 Hz), and
                         # the people detector takes ~30 ms: 4 frames (267 ms) cover both.
  thermal_camera:
    backend: sim
    id: thermal0
    rate_hz: 8.7
    width: 160
    height: 120
    queue: 4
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

# usard on the robot: every device is real. Installed as /etc/usard/usard.yaml.
# Outputs go to $STATE_DIRECTORY (/var/lib/usard), the status socket to
# $RUNTIME_DIRECTORY (/run/usard).
version: 1
mode: real
log_level: info
# Every sensor's mount and model (relative to this file): the laser's offset
# for SLAM, the cameras for the world model and the simulator's renders.
robot_description: robot-description.yaml

outputs:
  directory: ""          # empty: $STATE_DIRECTORY, else /var/lib/usard
  trajectory_rate_hz: 10
  max_mission_hours: 8

status:
  socket: ""             # empty: $RUNTIME_DIRECTORY/usard.sock
  max_clients: 64

fusion:
  snapshot_rate_hz: 20
  max_sensor_latency_s: 0.1       # how long fusion waits for a late sensor (detections never hold it)

# The SLAM front end and the robot-state EKF (the laser's mount is in the
# robot description).
slam:
  enabled: true
  resolution_m: 0.05
  levels: 3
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
    backend: hokuyo-serial
    id: laser0
    endpoint: /dev/usard/hokuyo-0
    rate_hz: 40
    beams: 1081
    fov_deg: 270
    range_max_m: 30
  visual_camera:
    backend: v4l2
    id: camera0
    endpoint: /dev/v4l/by-id/usb-camera-video-index0
    rate_hz: 15
    width: 640
    height: 480
  thermal_camera:
    backend: lepton-uvc
    id: thermal0
    endpoint: "1e4e:0100"
    rate_hz: 8.7
    width: 160
    height: 120
  imu:
    backend: xsens-mti
    id: imu0
    endpoint: /dev/usard/xsens-0
    rate_hz: 100
  wheel_encoders:
    backend: canopen
    id: wheels0
    endpoint: can0
    rate_hz: 50
    wheel_radius_m: 0.1
    track_width_m: 0.5
    ticks_per_revolution: 4096

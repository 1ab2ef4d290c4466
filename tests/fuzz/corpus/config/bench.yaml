# usard on the hardware-in-the-loop bench: the real laser and IMU on the
# bench, the cameras and the wheels simulated. Real time (monotonic clock).
version: 1
mode: real
log_level: debug

simulation:
  scenario: builtin:circle-room   # what the simulated devices see
  seed: 7

outputs:
  directory: bench-out

status:
  socket: ""             # empty: bench-out/usard.sock

devices:
  laser:
    backend: hokuyo-tcp
    id: laser0
    endpoint: 192.168.0.10:10940
    rate_hz: 40
  visual_camera:
    backend: sim
    id: camera0
    rate_hz: 15
  thermal_camera:
    backend: sim
    id: thermal0
    rate_hz: 8.7
  imu:
    backend: xsens-mti
    id: imu0
    endpoint: /dev/usard/xsens-0
    rate_hz: 100
  wheel_encoders:
    backend: sim
    id: wheels0
    rate_hz: 50

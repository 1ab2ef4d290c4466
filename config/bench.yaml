# usard on the hardware-in-the-loop bench: the real laser and IMU on the
# bench, the cameras and the wheels simulated. Real time (monotonic clock).
# A device marked `required: true` that cannot be opened stops the start
# (exit 69, naming the device and why); any other missing device is retried
# with backoff while the rest runs, and shows as "error" in `usarctl status`.
# Rehearse without the bench: tools/emulators serves a Hokuyo on TCP or a pty
# and an MTi on a pty (see README, "Real drivers").
version: 1
mode: real
log_level: debug
# Every sensor's mount and model (relative to this file): the laser's offset
# for SLAM, the cameras for the world model and the simulator's renders.
robot_description: robot-description.yaml

simulation:
  scenario: builtin:circle-room   # what the simulated devices see
  seed: 7

outputs:
  directory: bench-out

status:
  socket: ""             # empty: bench-out/usard.sock

devices:
  laser:
    backend: hokuyo-tcp          # UST-10LX/20LX; hokuyo-serial for URG/UTM on /dev/serial/by-id/...
    id: laser0
    endpoint: 192.168.0.10:10940
    required: true               # no laser, no SLAM: refuse to start
    rate_hz: 40
    scip:
      measurement: MD            # ME adds intensities
      cluster: 1
      time_sync_round_trips: 10  # TM1 round trips before streaming: where the scan latency comes from
  visual_camera:
    backend: sim                 # v4l2, endpoint /dev/v4l/by-id/usb-...-video-index0 (MJPG, 640x480)
    id: camera0
    rate_hz: 15
  thermal_camera:
    backend: sim                 # lepton-uvc, endpoint 1e4e:0100 (or 1e4e:0100:SERIAL); the kernel's
    id: thermal0                 # uvcvideo path instead: lepton-v4l2, endpoint /dev/usard/thermal-0
    rate_hz: 8.7
  imu:
    backend: xsens-mti
    id: imu0
    endpoint: /dev/usard/xsens-0
    required: false              # dead reckoning degrades without it; keep running
    rate_hz: 100
    xsens:
      baud: 921600
      magnetic_field_ut_per_unit: 50
  wheel_encoders:
    backend: sim
    id: wheels0
    rate_hz: 50

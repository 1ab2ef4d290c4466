# The robot's sensors: where each is mounted and what model it has. The daemon
# takes the laser's offset for SLAM and the cameras' models and mounts for the
# world model from here; the simulator renders what these cameras would see.
# Measure the mounts on your robot and put its calibration files beside this one.
#
# Robot frame: x forward, y left, z up, from the floor below the centre between
# the wheels. yaw_deg turns a sensor left, pitch_deg down (positive looks at the
# floor), roll_deg about its forward axis.
version: 1

# A Hokuyo UTM-30LX: its scan plane is horizontal at the mount's height.
laser:
  position: [0.2, 0.0, 0.18]
  yaw_deg: 0

# The people and hazmat camera. model: an ideal camera (centred, square pixels,
# no distortion) of this size and horizontal field of view; or, for a calibrated
# camera, calibration: a ROS camera_info or OpenCV FileStorage YAML file
# (relative to this file; see calibration/visual-camera.example.yaml). Its size
# must be the one the device streams (devices.visual_camera.width and height).
visual_camera:
  position: [0.15, 0.0, 0.62]
  pitch_deg: 5
  model: {width: 640, height: 480, hfov_deg: 65}
  # calibration: calibration/visual-camera.yaml

# A FLIR Lepton 3.5 (160x120, 57 degrees).
thermal_camera:
  position: [0.15, 0.06, 0.56]
  pitch_deg: 5
  model: {width: 160, height: 120, hfov_deg: 57}

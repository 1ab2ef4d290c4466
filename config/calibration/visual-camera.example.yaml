# A ROS camera_info file, as camera_calibration writes it: the visual
# camera of the simulated robot (640x480, 65 degrees, no distortion). Point
# robot.visual_camera.calibration at the file your calibration wrote.
image_width: 640
image_height: 480
camera_name: visual0
camera_matrix:
  rows: 3
  cols: 3
  data: [502.4, 0, 320, 0, 502.4, 240, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0, 0, 0, 0, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [502.4, 0, 320, 0, 0, 502.4, 240, 0, 0, 0, 1, 0]

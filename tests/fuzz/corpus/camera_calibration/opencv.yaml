%YAML:1.0
---
calibration_time: "Mon Dec 21 10:00:00 2026"
nr_of_frames: 20
image_width: 160
image_height: 120
board_width: 9
board_height: 6
square_size: 2.5e-02
flags: 0
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1.5437e+02, 0., 8.0e+01, 0., 1.5437e+02, 6.0e+01, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -0.31, 0.12, 1.0e-03, -5.0e-04, -0.02 ]
avg_reprojection_error: 0.21

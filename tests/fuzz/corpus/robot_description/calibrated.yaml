version: 1
laser: {position: [0.1, 0.0, 0.2], yaw_deg: 180}
visual_camera:
  position: [0.15, 0.0, 0.62]
  pitch_deg: 5
  roll_deg: 1
  calibration: ../calibration/visual-camera.example.yaml
thermal_camera: {position: [0.15, 0.06, 0.56], model: {width: 160, height: 120, hfov_deg: 57}}

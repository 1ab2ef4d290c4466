version: 2
laser: {position: [0.1, 0.0], pitch_deg: 4}
visual_camera: {position: [0, 0, 0], model: {width: 640, height: 480, hfov_deg: 65}, calibration: x.yaml}
thermal_camera: {position: [0, 0, 0]}
extra: 1

image_width: 0
camera_matrix: {rows: 3, cols: 3, daðta: [1, 2]}

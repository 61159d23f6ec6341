image_width: 640
image_height: 480
camera_name: camera_color
camera_matrix:
  rows: 3
  cols: 3
  data: [613.374734117673, 0.0, 320.6532857353115, 0.0, 604.3962537907174, 241.30792991874753, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.0824721701197579, -0.05148164261890502, 0.002020485116438517, -0.0007530114850676275, 0.1755041434172155]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [613.374734117673, 0.0, 320.6532857353115, 0.0, 0.0, 604.3962537907174, 241.30792991874753, 0.0, 0.0, 0.0, 1.0, 0.0]

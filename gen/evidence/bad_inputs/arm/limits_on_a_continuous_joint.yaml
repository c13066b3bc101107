name: probe
convention: urdf
gravity: [0, 0, 0]
task: [x]
joints:
  - {type: continuous, axis: [0, 0, 1], limits: [-1, 1]}

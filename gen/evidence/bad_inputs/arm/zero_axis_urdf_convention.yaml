name: probe
convention: urdf
gravity: [0, 0, 0]
task: [x]
joints:
  - {type: revolute, axis: [0, 0, 0]}

name: probe
convention: standard
gravity: [0, 0, -9.81]
strict_inertia: maybe
task: [x, y, z]
joints:
  - type: revolute
    a: 0.3
    alpha: pi/2
    d: 0.1
    theta: 0
    limits: [-2, 2]
    mass: 1.5
    com: [0, 0, 0.1]
    inertia: [0.02, 0.02, 0.01, 0, 0, 0]
  - type: prismatic
    a: 0.2
    alpha: 0
    d: 0
    theta: 0
    mass: 1

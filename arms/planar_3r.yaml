# A redundant planar arm: three revolute joints about z, task [x, y], gravity along -y.
# Uniform slender links (I = m l^2 / 12 about the centre of mass).
name: planar_3r
convention: standard
gravity: [0, -9.81, 0]
task: [x, y]
joints:
  - {type: revolute, a: 0.5, alpha: 0, d: 0, theta: 0, limits: [-pi, pi],
     mass: 4.0, com: [-0.25, 0, 0], inertia: [0, 0.08333333333333333, 0.08333333333333333, 0, 0, 0]}
  - {type: revolute, a: 0.4, alpha: 0, d: 0, theta: 0, limits: [-pi, pi],
     mass: 3.0, com: [-0.2, 0, 0], inertia: [0, 0.04, 0.04, 0, 0, 0]}
  - {type: revolute, a: 0.3, alpha: 0, d: 0, theta: 0, limits: [-pi, pi],
     mass: 1.5, com: [-0.15, 0, 0], inertia: [0, 0.01125, 0.01125, 0, 0, 0]}

# Franka Emika Panda, modified (Craig) DH as in Franka's documentation; the flange is
# 0.107 m along z7. Masses, centres of mass and inertias about the centre of mass
# (link-frame axes, which coincide with the modified-DH frames) are the values published
# in Franka's franka_description package (also used by MuJoCo Menagerie's Panda model),
# and so are the joint limits and the effort limits (87 N m for joints 1-4, 12 N m for 5-7).
name: panda
convention: modified
gravity: [0, 0, -9.81]
task: [x, y, z, rx, ry, rz]
tool: {xyz: [0, 0, 0.107], rpy: [0, 0, 0]}
joints:
  - {type: revolute, a: 0, alpha: 0, d: 0.333, theta: 0, effort: 87, limits: [-2.8973, 2.8973],
     mass: 4.970684, com: [0.003875, 0.002081, -0.04762],
     inertia: [0.70337, 0.70661, 0.009117, -0.000139, 0.019169, 0.006772]}
  - {type: revolute, a: 0, alpha: -pi/2, d: 0, theta: 0, effort: 87, limits: [-1.7628, 1.7628],
     mass: 0.646926, com: [-0.003141, -0.02872, 0.003495],
     inertia: [0.007962, 0.02811, 0.025995, -0.003925, 0.000704, 0.010254]}
  - {type: revolute, a: 0, alpha: pi/2, d: 0.316, theta: 0, effort: 87, limits: [-2.8973, 2.8973],
     mass: 3.228604, com: [0.027518, 0.039252, -0.066502],
     inertia: [0.037242, 0.036155, 0.01083, -0.004761, -0.012805, -0.011396]}
  - {type: revolute, a: 0.0825, alpha: pi/2, d: 0, theta: 0, effort: 87, limits: [-3.0718, -0.0698],
     mass: 3.587895, com: [-0.05317, 0.104419, 0.027454],
     inertia: [0.025853, 0.019552, 0.028323, 0.007796, 0.008641, -0.001332]}
  - {type: revolute, a: -0.0825, alpha: -pi/2, d: 0.384, theta: 0, effort: 12, limits: [-2.8973, 2.8973],
     mass: 1.225946, com: [-0.011953, 0.041065, -0.038437],
     inertia: [0.035549, 0.029474, 0.008627, -0.002117, 0.000229, -0.004037]}
  - {type: revolute, a: 0, alpha: pi/2, d: 0, theta: 0, effort: 12, limits: [-0.0175, 3.7525],
     mass: 1.666555, com: [0.060149, -0.014117, -0.010517],
     inertia: [0.001964, 0.004354, 0.005433, 0.000109, 0.000341, -0.001158]}
  - {type: revolute, a: 0.088, alpha: pi/2, d: 0, theta: 0, effort: 12, limits: [-2.8973, 2.8973],
     mass: 0.735522, com: [0.010517, -0.004252, 0.061597],
     inertia: [0.012516, 0.010027, 0.004815, -0.000428, -0.000741, -0.001196]}

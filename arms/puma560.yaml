# Unimation Puma 560, standard DH, with the classic dynamic parameters of Corke &
# Armstrong-Helouvry, "A search for consensus among model parameters reported for the
# PUMA 560 robot" (ICRA 1994), as in Robotics Toolbox for Python's Puma560 model
# (d1 = 0.672 m from the mounting surface to the shoulder axis). Armature is the
# reflected motor inertia Jm G^2. Joint limits from Wang & Chen (1991).
# Every number is as published. Link 1 has mass 0 and inertia [0, 0.35, 0]: only Iyy, the
# moment about joint 1's axis, was identified (link 1 only ever turns about it). Link 3's
# tensor [0.066, 0.086, 0.0125] breaks the triangle inequality (0.066 + 0.0125 < 0.086).
# Both are what reduced, identified models look like; the loader warns and keeps them.
name: puma560
convention: standard
gravity: [0, 0, -9.81]
task: [x, y, z, rx, ry, rz]
joints:
  - {type: revolute, a: 0, alpha: pi/2, d: 0.672, theta: 0, limits: [-160*pi/180, 160*pi/180],
     mass: 0, com: [0, 0, 0], inertia: [0, 0.35, 0, 0, 0, 0], armature: 200e-6*62.6111*62.6111}
  - {type: revolute, a: 0.4318, alpha: 0, d: 0, theta: 0, limits: [-45*pi/180, 225*pi/180],
     mass: 17.4, com: [-0.3638, 0.006, 0.2275], inertia: [0.13, 0.524, 0.539, 0, 0, 0], armature: 200e-6*107.815*107.815}
  - {type: revolute, a: 0.0203, alpha: -pi/2, d: 0.15005, theta: 0, limits: [-225*pi/180, 45*pi/180],
     mass: 4.8, com: [-0.0203, -0.0141, 0.070], inertia: [0.066, 0.086, 0.0125, 0, 0, 0], armature: 200e-6*53.7063*53.7063}
  - {type: revolute, a: 0, alpha: pi/2, d: 0.4318, theta: 0, limits: [-110*pi/180, 170*pi/180],
     mass: 0.82, com: [0, 0.019, 0], inertia: [1.8e-3, 1.3e-3, 1.8e-3, 0, 0, 0], armature: 33e-6*76.0364*76.0364}
  - {type: revolute, a: 0, alpha: -pi/2, d: 0, theta: 0, limits: [-100*pi/180, 100*pi/180],
     mass: 0.34, com: [0, 0, 0], inertia: [0.3e-3, 0.4e-3, 0.3e-3, 0, 0, 0], armature: 33e-6*71.923*71.923}
  - {type: revolute, a: 0, alpha: 0, d: 0, theta: 0, limits: [-266*pi/180, 266*pi/180],
     mass: 0.09, com: [0, 0, 0.032], inertia: [0.15e-3, 0.15e-3, 0.04e-3, 0, 0, 0], armature: 33e-6*76.686*76.686}

# Stanford (Scheinman) arm, standard DH; joint 3 is prismatic (stroke 12 to 50 inch).
# Kinematics from Stanford AIM-177 (Figure 2.3), masses, inertias and armature from
# Paul (1981, Tables 6.5 and 6.6), exactly as the Robotics Toolbox for Python tabulates
# them (models/DH/Stanford.py), the numbers people copy. Some are implausible for a 1 m
# arm (link 3's centre of mass 6.447 m out; link 5's tensor [0.003, 0.0004, 0] breaks the
# triangle inequality, for which the loader warns); they are kept as published. This arm
# is bundled to exercise a prismatic joint, not as an identified model.
name: stanford
convention: standard
gravity: [0, 0, -9.81]
task: [x, y, z, rx, ry, rz]
joints:
  - {type: revolute, a: 0, alpha: -pi/2, d: 0.412, theta: 0, limits: [-170*pi/180, 170*pi/180],
     mass: 9.29, com: [0, 0.0175, -0.1105], inertia: [0.276, 0.255, 0.071, 0, 0, 0], armature: 0.953}
  - {type: revolute, a: 0, alpha: pi/2, d: 0.154, theta: 0, limits: [-170*pi/180, 170*pi/180],
     mass: 5.01, com: [0, -1.054, 0], inertia: [0.108, 0.018, 0.100, 0, 0, 0], armature: 2.193}
  - {type: prismatic, a: 0.0203, alpha: 0, d: 0, theta: -pi/2, limits: [12*0.0254, 50*0.0254],
     mass: 4.25, com: [0, 0, -6.447], inertia: [2.51, 2.51, 0.006, 0, 0, 0], armature: 0.782}
  - {type: revolute, a: 0, alpha: -pi/2, d: 0, theta: 0, limits: [-170*pi/180, 170*pi/180],
     mass: 1.08, com: [0, 0.092, -0.054], inertia: [0.002, 0.001, 0.001, 0, 0, 0], armature: 0.106}
  - {type: revolute, a: 0, alpha: pi/2, d: 0, theta: 0, limits: [-90*pi/180, 90*pi/180],
     mass: 0.63, com: [0, 0.566, 0.003], inertia: [0.003, 0.0004, 0, 0, 0, 0], armature: 0.097}
  - {type: revolute, a: 0, alpha: 0, d: 0.263, theta: 0, limits: [-170*pi/180, 170*pi/180],
     mass: 0.51, com: [0, 0, 1.554], inertia: [0.013, 0.013, 0.0003, 0, 0, 0], armature: 0.020}

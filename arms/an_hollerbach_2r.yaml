# The two-link planar arm of An & Hollerbach (1987, Case 2), as used in Section 6 of
# Fisher & Mujtaba (1991). Links of l1 = 0.462 m and l2 = 0.4445 m, centres of mass at
# mid-link, I1 = 8.095 and I2 = 0.253 kg m^2 about the centres of mass (z axis).
# In standard DH link frame i sits at the far end of link i with x along the link, so
# mid-link is com = [-l/2, 0, 0]. The paper gives only Izz, the one moment planar motion
# needs, and it is written as given: inertia_data: planar says so (the loader notes it in one
# line; [0, 0, Izz] is no rigid body's tensor, which does not matter for motion about z alone).
name: an_hollerbach_2r
inertia_data: planar
convention: standard
gravity: [0, 0, 0]
task: [x, y]
joints:
  - type: revolute
    a: 0.462
    alpha: 0
    d: 0
    theta: 0
    limits: [-pi, pi]
    mass: 120.1
    com: [-0.231, 0, 0]
    inertia: [0, 0, 8.095, 0, 0, 0]
  - type: revolute
    a: 0.4445
    alpha: 0
    d: 0
    theta: 0
    limits: [-pi, pi]
    mass: 2.104
    com: [-0.22225, 0, 0]
    inertia: [0, 0, 0.253, 0, 0, 0]

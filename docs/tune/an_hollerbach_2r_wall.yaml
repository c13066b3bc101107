# Gains of an_hollerbach_2r by hybridgen tune (hybridgen docs tune); see report.md for the evidence.
# kf, force_damping: per task row; the search has one value of each, written on every row.
arm: an_hollerbach_2r
arm_sha256: f899949999b169c18c8b5bbd1c1fe656d5933e1e72d082a1cd56cbb47c932aef
status: feasible
kp: [384911.2142545571, 8727.671563804532]
kv: [7554.342659930672, 171.29098653049138]
kf: [0.001, 0.001]
force_damping: [697.5525465575992, 697.5525465575992]
parameters: {w: 156.37114202227565, zeta: 1.5344852854556303, alpha: 0.9999932869320596,
  m_bar: 2.370370663840661}
settings:
  rate: 1000.0
  period: 0.001
  delay: 1
  formulation: min_norm
  stiffness: [1000.0, 1000000.0]
  rotational_stiffness: [1000.0, 1000000.0]
  selections: ['y:x']
  bandwidth: null
  step: null
  configurations: null
worst_radius: {search: 0.9985636974418314, independent: 0.9986643813007888}

# Gains of an_hollerbach_2r by hybridgen tune (docs/tune.md); see report.md for the evidence.
# kf, force_damping: per task row; the search has one value of each, written on every row.
arm: an_hollerbach_2r
arm_sha256: f899949999b169c18c8b5bbd1c1fe656d5933e1e72d082a1cd56cbb47c932aef
status: feasible
kp: [247926.34083569236, 5621.464360150079]
kv: [7444.0149953324, 168.78507080623805]
kf: [0.017453645063482078, 0.017453645063482078]
force_damping: [702.3069681744745, 702.3069681744745]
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
worst_radius: {search: 0.9985563947970356, independent: 0.9986557125752421}

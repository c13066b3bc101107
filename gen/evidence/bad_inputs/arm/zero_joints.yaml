name: probe
convention: standard
gravity: [0, 0, 0]
task: [x]
joints: []

name: probe
joints: [unclosed

# YAML anchors and aliases repeat a link; flow and block styles mix; sections may be empty.
name: anchors
system:
  gravity: 1.0
  links:
    - &rod {length: 1.0, mass: 1.0}
    - *rod
  payload_mass: 1.0
task:
  duration: 1.5
  q0:
    - pi/6
    - pi/6
  qf: [-pi/6, -pi/6]
controls:
objective:
environment:
  wall: null

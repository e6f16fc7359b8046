# Only what has no default: the links, the duration and the two poses.
system:
  links:
    - {length: 1.0, mass: 1.0}
    - {length: 0.8, mass: 0.5}
task:
  duration: 2
  q0: [0, 0]
  qf: [pi/2, -pi/4]

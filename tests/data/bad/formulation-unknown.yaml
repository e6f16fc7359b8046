# an unknown formulation
# expect: formulation: unknown value 'bogus' \(valid: forward, inverse\)
# line: 4
formulation: bogus  # <-
name: bad-example
system:
  gravity: 1.0
  links:
    - {length: 1.0, mass: 1.0}
    - {length: 1.0, mass: 1.0}
task:
  duration: 1.5
  q0: [pi/6, pi/6]
  qf: [-pi/6, -pi/6]
  time_points: 101

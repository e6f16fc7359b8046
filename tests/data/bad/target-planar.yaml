# a Cartesian target for a planar arm
# expect: task\.target: a Cartesian target needs a URDF robot \(system\.kind: urdf; found planar-serial\)
# line: 13
name: bad-example
system:
  gravity: 1.0
  links:
    - {length: 1.0, mass: 1.0}
    - {length: 1.0, mass: 1.0}
task:
  duration: 1.5
  q0: [pi/6, pi/6]
  target: {position: [1.0, 0.5, 0.0]}  # <-

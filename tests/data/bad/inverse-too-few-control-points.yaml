# the inverse formulation fixes four control points: four leave none free
# expect: controls\.control_points: formulation: inverse fixes four control points
# line: 18
name: bad-example
formulation: inverse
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
controls:
  degree: 3
  control_points: 4  # <-

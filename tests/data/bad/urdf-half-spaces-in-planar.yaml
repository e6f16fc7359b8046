# half-spaces around a planar arm
# expect: environment\.half_spaces: half_spaces bound a 3-D robot \(system\.kind: urdf\); a planar-serial problem takes a wall
# line: 18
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
controls:
  torque_limits: [-10, 10]
environment:
  wall: {point: [0, 0], normal: [1, 0]}
  half_spaces:  # <-
    - {point: [0, 0, 0], normal: [0, 0, 1]}
  obstacles:
    - {shape: circle, center: [0.75, 0.95], radius: 0.23}

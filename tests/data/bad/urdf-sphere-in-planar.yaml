# a sphere obstacle around a planar arm
# expect: environment\.obstacles\.0\.shape: a sphere is an obstacle of a 3-D robot \(system\.kind: urdf\); a planar-serial problem takes: circle
# line: 19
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
  obstacles:
    - {shape: sphere, center: [0.75, 0.95, 0.0], radius: 0.23}  # <-

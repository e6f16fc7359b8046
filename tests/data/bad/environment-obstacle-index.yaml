# an uncertain radius of an obstacle the problem lacks
# expect: uncertainty\.parameters\.environment\.obstacles\.1\.radius: no obstacle 1: the problem has 1
# line: 15
name: bad-example
system:
  gravity: 1.0
  links:
    - {length: 1.0, mass: 1.0}
    - {length: 1.0, mass: 1.0}
  payload_mass: 1.0
uncertainty:
  order: 3
  parameters:
    payload_mass: {distribution: uniform, low: 0.5, high: 1.5}
    environment.obstacles.1.radius: {distribution: uniform, low: 0.2, high: 0.3}  # <-
task:
  duration: 1.5
  q0: [pi/6, pi/6]
  qf: [-pi/6, -pi/6]
  time_points: 101
controls:
  control_points: 12
  torque_limits: [-10, 10]
environment:
  wall: {point: [0, 0], normal: [1, 0]}
  obstacles:
    - {shape: circle, center: [0.75, 0.95], radius: 0.23}

# a normal radius that puts probability on radii <= 0
# expect: uncertainty\.parameters\.environment\.obstacles\.0\.radius: normal\(mean=0\.23, std=0\.1\) puts probability 0\.0107 on an obstacle radius <= 0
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
    environment.obstacles.0.radius: {distribution: normal, mean: 0.23, std: 0.1}  # <-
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

# an uncertain wall offset without a wall
# expect: uncertainty\.parameters\.environment\.wall\.offset: the problem has no wall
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
    environment.wall.offset: {distribution: uniform, low: -0.01, high: 0.0}  # <-
task:
  duration: 1.5
  q0: [pi/6, pi/6]
  qf: [-pi/6, -pi/6]
  time_points: 101
controls:
  control_points: 12
  torque_limits: [-10, 10]
environment:
  obstacles:
    - {shape: circle, center: [0.75, 0.95], radius: 0.23}

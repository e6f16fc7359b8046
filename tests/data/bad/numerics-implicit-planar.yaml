# the implicit closed-loop integrator on a planar arm
# expect: numerics\.closed_loop_integrator: the implicit closed-loop integrator is built for system\.kind: urdf only
# line: 31
name: bad-example
system:
  gravity: 1.0
  links:
    - {length: 1.0, mass: 1.0}
    - {length: 1.0, mass: 1.0}
  payload_mass: 1.0
  joint_damping: [0.0, 0.0]
uncertainty:
  order: 5
  collocation: {factor: 3}
  parameters:
    payload_mass: {distribution: uniform, low: 0.5, high: 1.5}
task:
  duration: 1.5
  q0: [pi/6, pi/6]
  qf: [-pi/6, -pi/6]
  time_points: 101
controls:
  degree: 3
  control_points: 12
  torque_limits: [-10, 10]
environment:
  wall: {point: [0, 0], normal: [1, 0]}
  obstacles:
    - {shape: circle, center: [0.75, 0.95], radius: 0.23}
numerics:
  closed_loop_integrator: implicit  # <-
objective:
  effort: 1.0

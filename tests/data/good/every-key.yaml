# Every key given, with values other than the defaults.
name: every-key_1.0
system:
  kind: planar-serial
  gravity: 9.81
  links:
    - {length: 0.6, mass: 1.2, com: 0.25, inertia: 0.05}
    - {length: 0.5, mass: 0.8}
    - {length: 0.4, mass: 0.5, com: 0.4}
  payload_mass: 0
  joint_damping: [0.1, 0.05, 1e-2]
uncertainty:
  order: 2
  collocation: {factor: 2.5, rule: qr-gauss}
  truncation: {q_norm: 0.75, max_interaction: 2}
  parameters:
    links.0.mass: {distribution: beta, alpha: 2, beta: 5, low: 0.8, high: 1.2}
    gravity: {distribution: gamma, shape: 400, scale: 0.0245}
    q0.0: {distribution: uniform, low: 0.50, high: 0.55}
    links.1.length: {distribution: normal, mean: 0.5, std: 0.01}
    joint_damping.2: {distribution: gamma, shape: 2, scale: 0.01, loc: 0.001}
    links.2.com: {distribution: uniform, low: 0.3, high: 0.4}
task:
  duration: 2.5
  q0: [0.52, pi/6, -pi/6]
  qd0: [0, 0.1, 0]
  qf: [-pi/6, -pi/4, 2*pi/12]
  qdf: [0, 0, -0.1]
  time_points: 51
controls:
  degree: 2
  control_points: 4
  torque_limits: [[-60, 60], [-.inf, .inf], [-5, 2**3]]
  initial:
    - [0, 0, 0]
    - [1, -1, 1]
    - [2, -2, 2]
    - [0, 0, 0]
environment:
  wall: {point: [-0.1, 0], normal: [1, 0.2]}
  obstacles:
    - {shape: circle, center: [0.95, 0.25], radius: 0.15}
    - {shape: circle, center: [0.2, 1.3], radius: 0.1}
objective:
  effort: 0.5
  terminal_variance: 2
  terminal_mean_error: 0.1
  power: 0.01
constraints:
  sigma_factor: 3
  mode: worst-case
  coverage: 0.99
  terminal: none
solver:
  max_iterations: 50
  tolerance: 1.0e-6
  warm_start: none
  starts: 4
numerics:
  method: dop853
  max_step: 0.01
  seed: 42

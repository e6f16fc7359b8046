# The paper's pick-and-place case study (section 6), uncertain terminal-variance-optimal
# design: (17) with the objective (20) instead of the effort; the paper reports a
# terminal-error std of (0.144, 0.114) m at an effort of 5910 (N m)^2.
#
# Fixed by the paper: as paper/uncertain-effort.yaml (every parameter one, t_f = 1.5 s,
# q(0) = (pi/6, pi/6), q(t_f) = (-pi/6, -pi/6), torques -10..10 N m, wall and obstacle,
# uncertain payload, 5th-order gPC, n_cp = 3 n_b = 18, mean +- 1 std constraints).
# Chosen here: the objective is the squared norm of the tip's terminal-error std
# (sigma_x^2 + sigma_y^2) alone, weight 1, effort weight 0; the payload U[0.5, 1.5] kg (the
# paper's "uniform, unity mean, 0.5 variance"); obstacle (circle r = 0.23 m at
# (0.75, 0.95) m), wall x >= 0, 12 cubic control points per joint and a 101-point grid are
# ours (the paper gives none); links are uniform rods.
name: paper-terminal-variance
system:
  kind: planar-serial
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
  qd0: [0, 0]
  qf: [-pi/6, -pi/6]
  qdf: [0, 0]
  time_points: 101
controls:
  degree: 3
  control_points: 12
  torque_limits: [-10, 10]
environment:
  wall: {point: [0, 0], normal: [1, 0]}
  obstacles:
    - {shape: circle, center: [0.75, 0.95], radius: 0.23}
objective:
  effort: 0.0
  terminal_variance: 1.0
constraints:
  sigma_factor: 1.0
  mode: sigma
solver:
  warm_start: deterministic

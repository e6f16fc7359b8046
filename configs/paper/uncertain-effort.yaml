# The paper's pick-and-place case study (section 6), uncertain effort-optimal design
# (eq. 17 with constraints 24); the paper reports J = 3530 (N m)^2 and a terminal-error std
# of (0.191, 0.133) m.
#
# Fixed by the paper: as paper/deterministic.yaml (every parameter one, t_f = 1.5 s,
# q(0) = (pi/6, pi/6), q(t_f) = (-pi/6, -pi/6), torques -10..10 N m, wall and obstacle),
# plus an uncertain payload mass, a 5th-order gPC (n_b = 6) and n_cp = 3 n_b = 18
# collocation points, constraints on mean +- 1 std, the deterministic optimum as the start.
# Chosen here: the paper's "uniform, unity mean, 0.5 variance" payload is read as
# U[0.5, 1.5] kg (a literal variance of 0.5 needs a width of 2.45 and admits negative
# masses); the obstacle (circle r = 0.23 m at (0.75, 0.95) m), the wall x >= 0, cubic
# splines with 12 control points per joint and a 101-point grid are ours (the paper gives
# none); links are uniform rods; the file's payload_mass 1.0 is the nominal (mean) value.
name: paper-uncertain-effort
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
  effort: 1.0
constraints:
  sigma_factor: 1.0
  mode: sigma
solver:
  warm_start: deterministic

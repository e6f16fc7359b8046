# The paper's uncertain-effort design (configs/paper/uncertain-effort.yaml: payload
# U[0.5, 1.5] kg) in a world seen by a camera: the obstacle's centre height is uncertain too,
# normal with a 2 cm std about 0.95 m (issue 19, "an uncertain world"), and the plan must
# keep every constraint for at least 99 % of the realisable systems (chance mode, p = 0.99;
# certify then checks 100/(1 - p) = 10,000 random systems on the true dynamics). The
# dynamics do not depend on the obstacle: only the distinct payloads among the samples are
# integrated.
#
# Measured (`motionuq solve configs/examples/paper-obstacle-chance.yaml`, a shared 2-CPU
# machine): converged in 65 s, effort 8347 (N m)^2 (the payload-only chance design: 8292);
# certify on 10,000 random systems and the 400-point support grid: 0.50 % of the random
# ones break a constraint, 95 % Clopper-Pearson interval [0.37 %, 0.66 %] <= 1 - p: holds.
name: paper-obstacle-chance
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
    environment.obstacles.0.center.1: {distribution: normal, mean: 0.95, std: 0.02}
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
  mode: chance
  probability: 0.99
solver:
  warm_start: deterministic

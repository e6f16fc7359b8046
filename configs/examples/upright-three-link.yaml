# A floor-mounted 3-link arm working above the horizontal (gravity unstable there), no
# joint damping, carries an uncertain payload (uniform 0.3-0.7 kg) from a pose leaning
# right over a pipe above its mount to a pose leaning left. Planned as a joint path
# (formulation: inverse) tracked by joint PD feedback (controller), worst-case mode;
# `--set controller=null` plans the same path for position control (inverse form).
#
# Why this task (measured when it was chosen, `motionuq solve` then `certify`):
# - Open loop cannot serve it: `--set formulation=forward --set controller=null` ends
#   `infeasible` after all 10 starts (27 s), its order-3 surrogate's LOO error 1.36, the
#   mean tip 1.1 m off target: the upright arm amplifies every torque error.
# - Closed loop (kp 200/100/50, kd 20/10/5: about the start pose's inertias times
#   (10 rad/s)^2 and 2 * 10 rad/s): converged, effort 15348, terminal tip-error std
#   (0.008, 0.011) m; certify: 0 of 2400 systems break a constraint, none saturates.
#   Inverse: converged, effort 15274, 0 of 2400 break one.
# - The pipe (circle r = 0.12 m at (0, 1.45) m) blocks the arm's straight-up pose (tip at
#   1.5 m): the path folds under it. The floor (y >= 0) is the mount's half-plane.
name: upright-three-link
system:
  kind: planar-serial
  gravity: 9.81
  links:
    - {length: 0.6, mass: 1.0}
    - {length: 0.5, mass: 0.8}
    - {length: 0.4, mass: 0.5}
  payload_mass: 0.5
  joint_damping: [0.0, 0.0, 0.0]
uncertainty:
  order: 3
  collocation: {factor: 3}
  parameters:
    payload_mass: {distribution: uniform, low: 0.3, high: 0.7}
task:
  duration: 2.0
  q0: [pi/3, -pi/6, -pi/6]
  qd0: [0, 0, 0]
  qf: [2*pi/3, pi/6, pi/6]
  qdf: [0, 0, 0]
  time_points: 101
formulation: inverse
controller: {kind: pd, kp: [200, 100, 50], kd: [20, 10, 5]}
controls:
  degree: 3
  control_points: 12
  torque_limits: [[-40, 40], [-20, 20], [-10, 10]]
environment:
  wall: {point: [0, 0], normal: [0, 1]}
  obstacles:
    - {shape: circle, center: [0.0, 1.45], radius: 0.12}
objective:
  effort: 1.0
constraints:
  mode: worst-case
solver:
  tolerance: 1.0e-6

# The paper's pick-and-place case study (section 6), deterministic design (eq. 4):
# effort-optimal motion of a 2-link planar arm; the paper reports J = 2770 (N m)^2.
#
# Fixed by the paper: every system parameter is one (link lengths 1 m, link masses 1 kg,
# payload 1 kg, gravity 1 m/s^2; we read "all parameters" as also making the joints
# undamped, 0), t_f = 1.5 s, q(0) = (pi/6, pi/6), q(t_f) = (-pi/6, -pi/6), zero joint
# velocities at both ends, torque bounds -10..10 N m, a wall the arm is mounted to and one
# obstacle.
# Chosen here, because the paper gives none: links are uniform rods (com at the middle,
# inertia m l^2 / 12); the wall is the plane x = 0 with the arm on the x >= 0 side; the
# obstacle is a circle of radius 0.23 m at (0.75, 0.95) m, placed where the deterministic
# optimum has to bend round it; cubic torque B-splines with 12 control points per joint; a task grid of 101
# points.
name: paper-deterministic
system:
  kind: planar-serial
  gravity: 1.0
  links:
    - {length: 1.0, mass: 1.0}
    - {length: 1.0, mass: 1.0}
  payload_mass: 1.0
  joint_damping: [0.0, 0.0]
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

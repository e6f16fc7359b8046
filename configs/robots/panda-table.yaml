# A Franka Panda (example-robot-data `panda`: 7 arm joints, fingers locked shut) lifts a
# payload of uncertain mass (uniform 0.5-2.5 kg; a point mass at the fingertips, 0.1 m
# beyond the hand flange) off a crate (the box: 0.25 x 0.25 x 0.30 m, the payload starting
# 2 cm above its top) and sets it down on the table (the half-space z >= 0, the payload
# ending 2 cm above it) on the robot's other side, in 2 s, within the URDF's torque limits
# (87 N m joints 1-4, 12 N m joints 5-7) and joint position and rate limits. Planned as a
# joint path for the position-controlled arm (formulation: inverse), worst-case mode: every
# limit holds for every payload mass. The payload moves no collision sphere, so on this path
# the uncertainty acts through the torques (effort, torque limits); see panda-table-com.yaml
# for a payload whose uncertain lever arm makes a torque limit bind, and the closed loop
# below for uncertain clearances.
#
# Collision model: the URDF's derived sphere cover (`motionuq validate` prints it) rounded to
# the millimetre, radii rounded up, with the 18 small finger spheres replaced by one 5 cm
# sphere at the fingertips that covers both fingers and stands for the payload (18 spheres,
# not 35). Task and collision model chosen so that the effort-optimal path has to touch.
#
# Measured (`motionuq solve FILE --set constraints.mode=M`, then `motionuq certify` on the
# result; a shared 2-CPU machine, so seconds vary by about 1.5x). The joint limits hold on
# the path's convex hull, at every instant (docs/method.md; the grid-row figures before it
# in brackets):
# - deterministic (`--set uncertainty=null`): converged, effort 30574 (N m)^2 [29477];
#   smallest clearance 0 (it touches the crate and the table on the grid; the check on the
#   10x finer grid finds penetration between grid times, so certify counts the one system
#   as breaking); no joint beyond a limit at any instant [rates 0.054 rad/s over].
# - sigma: converged, effort 30767 [29681] (the mean effort E[sum tau^2]); clearance 0;
#   certify: all 2400 systems break by 4.3 mm of penetration between grid times, none
#   beyond a joint limit [all, by 0.054 rad/s], none exceeds a torque limit.
# - worst-case (this file): converged, 15 s [43-66 s], effort 31392 [31149]; no joint margin
#   needed [0.054 rad/s]; certify: 0 of 2400 systems break a constraint.
# - closed loop (`--set "controller={kind: pd, kp: [600, 600, 600, 600, 250, 150, 50],
#   kd: [50, 50, 50, 20, 20, 20, 10]}"`), sigma: converged, 11 s, effort 31104 (the
#   implicit loop, the URDF default; `numerics.closed_loop_integrator=explicit`: 42 s,
#   effort 31104; 2026-12-25, load 4-5); its
#   mean - std clearance is 0, and certify (11 min, an earlier explicit plan) finds every system penetrating by up to
#   2.7 mm and over a rate limit by up to 0.046 rad/s (terminal tip error std about 1 mm):
#   tracking errors make the clearance uncertain. Re-measured with joint limits hard in
#   every mode (2026-12-25, `--workers 2`, quiet machine): not-certified, exit 1, in 32 s,
#   effort 31111: 122 of the first 250 systems checked pass a rate limit, by up to
#   0.019 rad/s (the check stops at the first chunk with one).
# - closed loop, worst-case (the gains above, this file's mode, `--workers 2`): converged
#   in 198 s, effort 32067.5, certify: 0 of 2400 systems break a constraint (closest
#   0.64 mm clear, joint limits 5.2e-5 inside). Before the compiled reference integrator
#   for URDF robots, it did not finish within 15 min.
name: panda-table
system:
  kind: urdf
  robot: panda
  joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4,
           panda_joint5, panda_joint6, panda_joint7]
  locked: {panda_finger_joint1: 0.0, panda_finger_joint2: 0.0}
  end_effector: {frame: panda_hand, offset: [0, 0, 0.1]}
  gravity: [0, 0, -9.81]
  payload: {mass: 1.5, com: [0, 0, 0.1], frame: panda_hand}   # nominal: the mean below
  joint_damping: [0, 0, 0, 0, 0, 0, 0]
  collision:
    - {frame: panda_link1, center: [0, -0.037, -0.13], radius: 0.125}
    - {frame: panda_link1, center: [0, -0.037, -0.007], radius: 0.125}
    - {frame: panda_link2, center: [0, -0.132, 0.037], radius: 0.126}
    - {frame: panda_link2, center: [0, -0.007, 0.037], radius: 0.126}
    - {frame: panda_link3, center: [-0.007, 0.028, -0.033], radius: 0.132}
    - {frame: panda_link3, center: [0.09, 0.028, -0.033], radius: 0.132}
    - {frame: panda_link4, center: [-0.089, 0.034, 0.028], radius: 0.133}
    - {frame: panda_link4, center: [0.007, 0.034, 0.028], radius: 0.133}
    - {frame: panda_link5, center: [0, 0.037, -0.185], radius: 0.135}
    - {frame: panda_link5, center: [0, 0.037, -0.027], radius: 0.135}
    - {frame: panda_link6, center: [-0.003, 0.015, 0.006], radius: 0.096}
    - {frame: panda_link6, center: [0.087, 0.015, 0.006], radius: 0.096}
    - {frame: panda_link7, center: [-0.013, 0.019, 0.079], radius: 0.077}
    - {frame: panda_link7, center: [0.05, 0.019, 0.079], radius: 0.077}
    - {frame: panda_hand, center: [0, -0.07, 0.02], radius: 0.067}
    - {frame: panda_hand, center: [0, -0.002, 0.02], radius: 0.067}
    - {frame: panda_hand, center: [0, 0.066, 0.02], radius: 0.067}
    - {frame: panda_hand, center: [0, 0, 0.1], radius: 0.05}    # fingers and payload
uncertainty:
  order: 3                      # the inverse form's torques are affine in the mass (order 1
                                # is exact for them); 3 for the closed loop's states
  parameters:
    payload.mass: {distribution: uniform, low: 0.5, high: 2.5}
task:
  duration: 2.0
  q0: [0.329, 0.043, 0.338, -1.917, -0.015, 1.957, 0.011]     # tip (0.45, 0.35, 0.37), hand down
  qf: [-0.613, 0.495, -0.046, -2.137, 0.045, 2.631, -0.031]   # tip (0.45, -0.35, 0.07), hand down
  time_points: 51
formulation: inverse
controls:
  degree: 3
  control_points: 12            # of the joint path, per joint
  torque_limits: urdf
environment:
  half_spaces:
    - {point: [0, 0, 0], normal: [0, 0, 1]}              # the table top
  obstacles:
    - {shape: box, center: [0.45, 0.35, 0.15], size: [0.25, 0.25, 0.3]}   # the crate
objective:
  effort: 1.0
constraints:
  mode: worst-case
solver:
  tolerance: 1.0e-6             # the default 1e-8 doubles the iterations for 0.05 % less effort

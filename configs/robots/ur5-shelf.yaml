# A UR5 (example-robot-data `ur5`, 6 joints) takes a payload of uncertain mass (uniform
# 1-3 kg; a point mass 5 cm beyond the tool flange) from the top of a shelf in front of it
# (a box 0.3 x 0.6 x 0.4 m, the payload starting 1 cm above its top) to a bin on its left
# (a box 0.3 x 0.3 x 0.2 m, the payload ending 1 cm above its rim), in 2 s, within the
# URDF's torque limits (150 N m joints 1-3, 28 N m wrists) and joint position and rate
# limits. Planned as a joint path for the position-controlled arm (formulation: inverse),
# worst-case mode. The effort-optimal path folds the elbow against its limit to shed the
# gravity load and keeps the payload low: it touches both the shelf (just after the start)
# and the bin (just before the end), so the clearances are where the design is decided.
#
# Collision model: the URDF's derived sphere cover rounded to the millimetre, radii
# rounded up, with the tiny ee_link sphere replaced by a 4 cm sphere at the tip for the
# payload (19 spheres). No floor: the cover's shoulder spheres reach 3.9 cm below the base's
# mounting plane (and the upper arm's first sphere 2.2 cm), so a half-space z >= 0 would
# refuse every pose; the shelf and the bin are the obstacles.
#
# Measured (`motionuq solve FILE --set constraints.mode=M`, then `motionuq certify`; a
# shared 2-CPU machine, so seconds vary by about 1.5x):
# The joint limits hold on the path's convex hull, at every instant (docs/method.md; the
# grid-row figures before it in brackets):
# - deterministic (`--set uncertainty=null`): converged, effort 26644 (N m)^2 [25156];
#   smallest clearance 0 (the payload sphere on the shelf and on the bin); the 10x finer
#   check finds penetration between grid times; no joint beyond a limit at any instant
#   [a rate 0.034 rad/s over].
# - sigma: converged, effort 26932 [25422] (the mean effort); clearance 0; certify: all 2400
#   systems break by 3.8 mm of penetration between grid times, none beyond a joint limit
#   [all], torques under the limits.
# - worst-case (this file): converged, 9 s [51-92 s], effort 27753 [26805]; no joint margin
#   needed [0.035 rad/s]; certify: 0 of 2400 systems break a constraint.
# - with 12 control points (grid rows, not re-measured): worst-case effort 25803, 5.5 mm
#   clearance, 111 s (three rounds).
# - closed loop (`--set "controller={kind: pd, kp: [1000, 1000, 500, 100, 100, 50],
#   kd: [100, 100, 50, 10, 10, 5]}"`), sigma: converged, 5.4 s, effort 27444 (the
#   implicit loop, the URDF default; explicit: 6.1 s, effort 27444; 2026-12-25, load 4-6);
#   certify (an earlier explicit plan) --samples 200 (600 systems, 72 s): every system penetrates by up to 5.2 mm and leaves a
#   rate limit by up to 0.059 rad/s (tip error std up to 2.9 mm): tracking errors make the
#   clearance uncertain. Closed-loop worst-case: not run (panda-table.yaml's took > 15 min).
name: ur5-shelf
system:
  kind: urdf
  robot: ur5
  joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint,
           wrist_2_joint, wrist_3_joint]
  end_effector: {frame: tool0, offset: [0, 0, 0.05]}
  gravity: [0, 0, -9.81]
  payload: {mass: 2.0, com: [0, 0, 0.05], frame: tool0}   # nominal: the mean below
  joint_damping: [0, 0, 0, 0, 0, 0]
  collision:
    - {frame: shoulder_link, center: [0, 0.005, -0.032], radius: 0.096}
    - {frame: shoulder_link, center: [0, 0.005, 0.035], radius: 0.096}
    - {frame: upper_arm_link, center: [0, 0.002, -0.005], radius: 0.106}
    - {frame: upper_arm_link, center: [0, 0.002, 0.104], radius: 0.106}
    - {frame: upper_arm_link, center: [0, 0.002, 0.213], radius: 0.106}
    - {frame: upper_arm_link, center: [0, 0.002, 0.322], radius: 0.106}
    - {frame: upper_arm_link, center: [0, 0.002, 0.43], radius: 0.106}
    - {frame: forearm_link, center: [0, -0.001, -0.009], radius: 0.096}
    - {frame: forearm_link, center: [0, -0.001, 0.089], radius: 0.096}
    - {frame: forearm_link, center: [0, -0.001, 0.187], radius: 0.096}
    - {frame: forearm_link, center: [0, -0.001, 0.284], radius: 0.096}
    - {frame: forearm_link, center: [0, -0.001, 0.382], radius: 0.096}
    - {frame: wrist_1_link, center: [0, 0.09, -0.031], radius: 0.065}
    - {frame: wrist_1_link, center: [0, 0.09, 0.021], radius: 0.065}
    - {frame: wrist_2_link, center: [0, -0.031, 0.091], radius: 0.064}
    - {frame: wrist_2_link, center: [0, 0.021, 0.091], radius: 0.064}
    - {frame: wrist_3_link, center: [0, 0.065, -0.017], radius: 0.047}
    - {frame: wrist_3_link, center: [0, 0.065, 0.023], radius: 0.047}
    - {frame: tool0, center: [0, 0, 0.05], radius: 0.04}            # the payload
uncertainty:
  order: 3                      # the inverse form's torques are affine in the mass (order 1
                                # is exact for them); 3 for the closed loop's states
  parameters:
    payload.mass: {distribution: uniform, low: 1.0, high: 3.0}
task:
  duration: 2.0
  q0: [-0.200, -1.432, 1.247, -1.386, -1.571, -1.771]   # tip (0.55, 0, 0.45), tool down
  qf: [1.371, -1.399, 1.725, -1.897, -1.571, -1.771]    # tip (0, 0.55, 0.25), tool down
  time_points: 51
formulation: inverse
controls:
  degree: 3
  control_points: 10            # of the joint path, per joint
  torque_limits: urdf
environment:
  obstacles:
    - {shape: box, center: [0.6, 0.0, 0.2], size: [0.3, 0.6, 0.4]}    # the shelf
    - {shape: box, center: [0.0, 0.6, 0.1], size: [0.3, 0.3, 0.2]}    # the bin
objective:
  effort: 1.0
constraints:
  mode: worst-case
solver:
  tolerance: 1.0e-6             # SLSQP ftol: the default 1e-8 costs iterations, not effort

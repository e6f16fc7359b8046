# panda-table.yaml with the set-down pose stated as the user states it: a Cartesian target
# (task.target) instead of seven joint angles. The tip (the payload, 0.1 m beyond the hand
# flange) goes 2 cm above the table at (0.45, -0.35, 0.07) m with the hand pointing down
# (roll pi) and its fingers along the world's y axis (yaw 0); everything else is
# panda-table's: the uncertain payload mass (uniform 0.5-2.5 kg), the crate and the table,
# the URDF's limits, a joint path in worst-case mode.
#
# On load the target is resolved to qf by inverse kinematics (docs/problem-file.md, "A
# Cartesian target"): `motionuq validate FILE` prints
#   # target: qf = [-0.426218, 0.508469, -0.222551, -2.1325, 0.21744, 2.62019, -0.0252561]
#   rad, from seed 0 (q0) of 16; residual 4.17e-14 m, 9.97e-14 rad
# (0.33 s on load: q0's descent reaches the target, then moves along the arm's
# self-motions to the pose nearest q0 on it), and the resolved problem it prints keeps the
# target with these angles as target.qf, so that a re-run of it plans from the same pose.
# panda-table's hand-picked qf is 0.31 rad away from this one (its hand's yaw is 0.12 rad).
#
# Measured (`motionuq solve FILE`, 2 cores): converged in 12 s wall, effort 33785.5 (N m)^2; its
# certify: 0 of 2400 systems break a constraint (worst clearance 0.67 mm, none beyond a
# joint limit: largest excess -2e-6 rad or rad/s). The result file's /task attrs hold
# qf_from_target, the residuals and the seed.
name: panda-target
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
  target:                       # the tip 2 cm above the table, the hand pointing down
    position: [0.45, -0.35, 0.07]
    orientation: [pi, 0, 0]     # roll pi: the hand's z axis down; yaw 0: fingers along y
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

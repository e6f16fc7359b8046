# the Panda's prismatic finger planned as an eighth joint, every per-joint value given for the seven arm joints
# expect: system\.joints\.7: joint 'panda_finger_joint1' is prismatic \(a sliding joint\); a planned joint must be revolute
# line: 11
# errors: 1
name: bad-example
system:
  kind: urdf
  robot: panda
  joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4,
           panda_joint5, panda_joint6, panda_joint7,
           panda_finger_joint1]  # <-
  locked: {panda_finger_joint2: 0.0}
  end_effector: {frame: panda_hand, offset: [0, 0, 0.1]}
  payload: {mass: 1.5, com: [0, 0, 0.1], frame: panda_hand}
  joint_damping: [0, 0, 0, 0, 0, 0, 0]
uncertainty:
  order: 3
  parameters:
    payload.mass: {distribution: uniform, low: 0.5, high: 2.5}
    joint_damping.6: {distribution: uniform, low: 0.0, high: 0.1}
task:
  duration: 2.0
  q0: [0.329, 0.043, 0.338, -1.917, -0.015, 1.957, 0.011]
  qd0: [0, 0, 0, 0, 0, 0, 0]
  qf: [-0.613, 0.495, -0.046, -2.137, 0.045, 2.631, -0.031]
  qdf: [0, 0, 0, 0, 0, 0, 0]
  time_points: 51
formulation: inverse
controls:
  degree: 3
  control_points: 12
  torque_limits: [[-87, 87], [-87, 87], [-87, 87], [-87, 87], [-12, 12], [-12, 12], [-12, 12]]
controller:
  kind: pd
  kp: [600, 600, 600, 600, 250, 150, 50]
  kd: [50, 50, 50, 20, 20, 20, 10]
environment:
  half_spaces:
    - {point: [0, 0, 0], normal: [0, 0, 1]}
  obstacles:
    - {shape: box, center: [0.45, 0.35, 0.15], size: [0.25, 0.25, 0.3]}

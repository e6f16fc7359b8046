# a finger (prismatic) among the planned joints
# expect: system\.joints\.7: joint 'panda_finger_joint1' is prismatic \(a sliding joint\); a planned joint must be revolute
# line: 9
name: bad-example
system:
  kind: urdf
  robot: panda
  joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4,
           panda_joint5, panda_joint6, panda_joint7, panda_finger_joint1]  # <-
  end_effector: {frame: panda_hand, offset: [0, 0, 0.1]}
uncertainty:
  order: 3
  parameters:
    payload.mass: {distribution: uniform, low: 0.5, high: 1.5}
task:
  duration: 2.0
  q0: [0.8, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785, 0.0]
  qf: [-0.8, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785, 0.0]
  time_points: 51
controls:
  control_points: 10
  torque_limits: urdf
environment:
  half_spaces:
    - {point: [0, 0, 0], normal: [0, 0, 1]}
  obstacles:
    - {shape: sphere, center: [0.5, 0.0, 0.4], radius: 0.1}
    - {shape: box, center: [0.45, -0.3, 0.15], size: [0.2, 0.2, 0.3]}

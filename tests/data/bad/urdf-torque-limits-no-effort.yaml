# torque_limits: urdf where a planned joint has no effort limit
# expect: controls\.torque_limits: urdf: the URDF gives no effort limit for side_joint; give the limits as pairs
# line: 17
name: bad-example
system:
  kind: urdf
  urdf: ../urdf-problems/test-arm.urdf
  joints: [shoulder, side_joint]
  end_effector: {frame: tool}
task:
  duration: 1.0
  q0: [0.0, 0.5]
  qf: [1.0, 0.8]
  time_points: 21
controls:
  control_points: 8
  torque_limits: urdf  # <-
environment:
  half_spaces:
    - {point: [0, 0, 0], normal: [0, 0, 1]}

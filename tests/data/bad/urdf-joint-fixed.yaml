# a fixed joint among the planned joints
# expect: system\.joints\.2: joint 'tool_joint' is fixed; a planned joint must be revolute
# line: 8
name: bad-example
system:
  kind: urdf
  urdf: ../urdf-problems/test-arm.urdf
  joints: [shoulder, elbow, tool_joint]  # <-
  end_effector: {frame: tool}
task:
  duration: 1.0
  q0: [0.0, 0.5, 0.0]
  qf: [1.0, 0.8, 0.0]
  time_points: 21
controls:
  control_points: 8
  torque_limits: [-40, 40]
environment:
  half_spaces:
    - {point: [0, 0, 0], normal: [0, 0, 1]}

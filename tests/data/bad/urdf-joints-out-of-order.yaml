# the planned joints listed tip first
# expect: system\.joints\.0: joint 'elbow' lies below planned joint 'shoulder', listed after it: list the planned joints from the base to the tip
# line: 9
# errors: 2
name: bad-example
system:
  kind: urdf
  urdf: ../urdf-problems/test-arm.urdf
  joints: [elbow, shoulder]  # <-
  end_effector: {frame: tool}
task:
  duration: 1.0
  q0: [0.0, 0.5]
  qf: [1.0, 0.8]
  time_points: 21
controls:
  control_points: 8
  torque_limits: [-40, 40]
environment:
  half_spaces:
    - {point: [0, 0, 0], normal: [0, 0, 1]}

# a collision sphere centre of two values
# expect: system\.collision\.0\.center: expected 3 values \(x, y, z in m, in the frame\), found 2
# line: 11
name: bad-example
system:
  kind: urdf
  urdf: ../urdf-problems/test-arm.urdf
  joints: [shoulder, elbow]
  end_effector: {frame: tool}
  collision:
    - {frame: upper, center: [0, 0.25], radius: 0.05}  # <-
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

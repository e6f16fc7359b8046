# a URDF file that does not exist
# expect: system\.urdf: no such URDF file: .*no-such-arm\.urdf
# line: 7
name: bad-example
system:
  kind: urdf
  urdf: no-such-arm.urdf  # <-
  joints: [shoulder, elbow]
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

# The two-joint test robot of test-arm.urdf (beside this file), read from its file: a
# shoulder about z and an elbow about y; the continuous wrist and the side branch locked.
name: test-arm
system:
  kind: urdf
  urdf: test-arm.urdf
  joints: [shoulder, elbow]
  locked: {wrist: 0.3}
  end_effector: {frame: tool, offset: [0, 0, 0.02]}
  payload: {mass: 0.5, com: [0, 0, 0.03], inertia: [[1e-3, 0, 0], [0, 1e-3, 0], [0, 0, 2e-3]]}
  joint_damping: [0.1, 0.05]
uncertainty:
  order: 2
  parameters:
    links.fore.mass: {distribution: uniform, low: 0.9, high: 1.1}
    payload.com.2: {distribution: normal, mean: 0.03, std: 0.002}
    q0.0: {distribution: uniform, low: -0.01, high: 0.01}
task:
  duration: 1.0
  q0: [0.0, 0.5]
  qf: [1.0, 0.8]
  time_points: 21
controls:
  control_points: 8
  torque_limits: [[-40, 40], [-20, 20]]
environment:
  half_spaces:
    - {point: [0, 0, 0], normal: [0, 0, 2]}
  obstacles:
    - {shape: sphere, center: [0.6, -0.6, 0.5], radius: 0.1}
    - {shape: box, center: [-0.5, 0.0, 0.3], size: [0.2, 0.4, 0.6], rpy: [0, 0, pi/4]}

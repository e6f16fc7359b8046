# an outward start rate next to joint 4's upper limit: the path's second control point, fixed by q0 and qd0, lies beyond it
# expect: task\.qd0\.3: the joint path's second control point, q0 \+ qd0 x 0\.0952381 s = -0\.00952381 rad, is outside the URDF limits of panda_joint4 \[-3\.0718, -0\.0698\]: the end conditions fix it
# line: 22
name: bad-example
system:
  kind: urdf
  robot: panda
  joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4,
           panda_joint5, panda_joint6, panda_joint7]
  locked: {panda_finger_joint1: 0.0, panda_finger_joint2: 0.0}
  end_effector: {frame: panda_hand, offset: [0, 0, 0.1]}
  gravity: [0, 0, -9.81]
  payload: {mass: 1.0, com: [0, 0, 0.1], frame: panda_hand}
  joint_damping: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
uncertainty:
  order: 3
  parameters:
    payload.mass: {distribution: uniform, low: 0.5, high: 1.5}
task:
  duration: 2.0
  q0: [0.8, -0.3, 0.0, -0.2, 0.0, 1.9, 0.785]
  qd0: [0, 0, 0, 2.0, 0, 0, 0]  # <-
  qf: [-0.8, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785]
  time_points: 51
formulation: inverse
controls:
  control_points: 10
  torque_limits: urdf
environment:
  half_spaces:
    - {point: [0, 0, 0], normal: [0, 0, 1]}
  obstacles:
    - {shape: sphere, center: [0.5, 0.0, 0.4], radius: 0.1}
    - {shape: box, center: [0.45, -0.3, 0.15], size: [0.2, 0.2, 0.3]}

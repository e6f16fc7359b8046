# panda-table.yaml with the crate where a camera saw it: its centre is uncertain, normal
# with a 1 cm std along each axis (issue 19, "an uncertain world"), beside the uncertain
# payload mass (uniform 0.5-2.5 kg). The crate's nominal top is 3 cm lower than in
# panda-table.yaml (5 cm below the payload's start): worst-case mode covers the central box
# holding probability 0.999 of the three centre coordinates (+-3.4 cm a side), and the
# start pose must clear the crate everywhere in it (an error otherwise). Only the distances
# depend on the crate, so the torques are the payload's alone: order 1 is exact for them;
# order 2 for the clearances to the moving crate.
#
# Measured (`motionuq solve configs/robots/panda-crate-uncertain.yaml`, a shared 2-CPU
# machine): converged in 80 s (13 s deterministic warm start), effort 33614 (N m)^2; its
# final check (the systems `motionuq certify` draws): 0 of 2256 systems (2000 random, none
# of them outside the covered box, and 256 on the support grid) break a constraint, the
# closest 0.65 mm clear (payload 0.5 kg, the crate at a corner of the box).
name: panda-crate-uncertain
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
  order: 2
  parameters:
    payload.mass: {distribution: uniform, low: 0.5, high: 2.5}
    environment.obstacles.0.center.0: {distribution: normal, mean: 0.45, std: 0.01}
    environment.obstacles.0.center.1: {distribution: normal, mean: 0.35, std: 0.01}
    environment.obstacles.0.center.2: {distribution: normal, mean: 0.12, std: 0.01}
task:
  duration: 2.0
  q0: [0.329, 0.043, 0.338, -1.917, -0.015, 1.957, 0.011]     # tip (0.45, 0.35, 0.37), hand down
  qf: [-0.613, 0.495, -0.046, -2.137, 0.045, 2.631, -0.031]   # tip (0.45, -0.35, 0.07), hand down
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
    - {shape: box, center: [0.45, 0.35, 0.12], size: [0.25, 0.25, 0.3]}   # the crate: centre uncertain
objective:
  effort: 1.0
constraints:
  mode: worst-case
solver:
  tolerance: 1.0e-6             # the default 1e-8 doubles the iterations for 0.05 % less effort

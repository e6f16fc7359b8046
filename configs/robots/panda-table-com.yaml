# panda-table.yaml's task (a Franka Panda lifts a payload off a crate and sets it down on
# the table, 2 s, the URDF's torque, joint position and rate limits, inverse formulation,
# worst-case mode) with the payload's centre of mass uncertain too: the part is held at an
# unknown point, its centre of mass anywhere from 5 to 20 cm beyond the hand flange along
# the hand's axis (payload.com.2 uniform 0.05-0.20 m) while its mass is uniform 0.5-2.5 kg.
# The longer lever arm loads the wrist (joint 6, limit 12 N m): here the uncertainty makes a
# torque limit bind, which the mass alone does not.
#
# Collision model, poses, crate and table as in panda-table.yaml (the 5 cm fingertip sphere
# stands for the payload, whose extent the uncertain centre of mass does not change).
#
# Measured (`motionuq solve FILE --set constraints.mode=M`, then `motionuq certify`; a
# shared 2-CPU machine; n_b = 10, n_cp = 30):
# The joint limits hold on the path's convex hull, at every instant (docs/method.md); the
# grid-row figures before it in brackets where they changed.
# - deterministic (`--set uncertainty=null`, mass 1.5 kg at 0.125 m): converged, effort
#   30163 (N m)^2 [29093]; smallest clearance 0 (touches the crate and the table; the finer
#   grid finds penetration between grid times); no joint beyond a limit at any instant
#   [rates 0.054 rad/s over the limit].
# - sigma: converged, effort 30389 [29366]; clearance 0; certify: none beyond a joint limit
#   [all]; the wrist torque and the geometry as measured before the hull rows (grid rows:
#   1.1 % of 2400 systems exceed the wrist torque limit, by up to 1.22 N m at 2.5 kg and
#   0.20 m; all break between grid times), not re-measured.
# - worst-case (this file; grid rows, not re-measured with the hull rows): converged, 49-82 s (mostly the planner's certify-and-tighten
#   checks on true systems), effort 30452; the wrist torque limit is active (0.06 N m
#   margin), 2.2 mm clearance and 0.038 rad/s rate margin kept by the tightening; certify:
#   0 of 2400 systems break a constraint (worst -0.05 mm), none exceeds a torque limit
#   (the closest 0.001 N m under it).
# - closed loop (panda-table.yaml's PD gains), sigma: converged, 131 s, effort 29709;
#   certify --samples 200 (600 systems, 3 min): every system penetrates by up to 3.7 mm and
#   leaves a rate limit by up to 0.082 rad/s, 3.3 % saturate a torque limit (the PD law
#   asks up to 14.5 N m more than the wrist has, at 2.5 kg and 0.20 m); tip error std 2 mm.
name: panda-table-com
system:
  kind: urdf
  robot: panda
  joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4,
           panda_joint5, panda_joint6, panda_joint7]
  locked: {panda_finger_joint1: 0.0, panda_finger_joint2: 0.0}
  end_effector: {frame: panda_hand, offset: [0, 0, 0.1]}
  gravity: [0, 0, -9.81]
  payload: {mass: 1.5, com: [0, 0, 0.125], frame: panda_hand}   # nominal: the means below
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
  order: 3                      # the inverse form's torques are polynomials of total degree 3
                                # in mass m and centre of mass c (m c^2): order 3 is exact for them
  parameters:
    payload.mass: {distribution: uniform, low: 0.5, high: 2.5}
    payload.com.2: {distribution: uniform, low: 0.05, high: 0.2}   # along the hand's axis [m]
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
    - {shape: box, center: [0.45, 0.35, 0.15], size: [0.25, 0.25, 0.3]}   # the crate
objective:
  effort: 1.0
constraints:
  mode: worst-case
solver:
  tolerance: 1.0e-6             # the default 1e-8 doubles the iterations for 0.05 % less effort

# The paper's uncertain effort design (configs/paper/uncertain-effort.yaml) on its 2-link
# planar arm written as a URDF (../urdf/paper_2link.urdf: links 1 m / 1 kg uniform rods
# turned into the vertical x-z plane), for tests/test_planar_as_urdf.py: the planar kind
# and the urdf kind must give the same numbers. Same task, gravity (1 m/s^2, along -z
# here, -y in the plane), payload (1 kg point mass at the tip, uniform 0.5-1.5 kg),
# spline, grid, torque bounds (the URDF's effort limits, 10 N m) and statistics; the wall
# and the obstacle are left out (a circle against a link segment is not a sphere against
# collision spheres), so the planar problem is compared with
# --set environment.obstacles=[] --set environment.wall=null. The deterministic design:
# --set uncertainty=null.
name: paper-2link-urdf
system:
  kind: urdf
  urdf: ../urdf/paper_2link.urdf
  joints: [joint1, joint2]
  end_effector: {frame: tip, offset: [0, 0, 0]}
  gravity: [0, 0, -1.0]
  payload: {mass: 1.0, com: [0, 0, 0], frame: tip}
  joint_damping: [0.0, 0.0]
uncertainty:
  order: 5
  collocation: {factor: 3}
  parameters:
    payload.mass: {distribution: uniform, low: 0.5, high: 1.5}
task:
  duration: 1.5
  q0: [pi/6, pi/6]
  qd0: [0, 0]
  qf: [-pi/6, -pi/6]
  qdf: [0, 0]
  time_points: 101
controls:
  degree: 3
  control_points: 12
  torque_limits: urdf
objective:
  effort: 1.0
constraints:
  sigma_factor: 1.0
  mode: sigma
solver:
  warm_start: deterministic

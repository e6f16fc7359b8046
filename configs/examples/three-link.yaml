# A 3-link arm under gravity carrying an uncertain payload, with an uncertain middle-link
# length, planned for the worst case over the (gPC surrogate's) support.
#
# The obstacle (circle r = 0.15 m at (0.95, 0.25) m) clears the start pose by 0.55 m and
# the target pose by 0.70 m (checked with motionuq.kinematics), but the straight line in
# joint space between them passes within 0.005 m of its center, so the plan must go round
# it. Static gravity torques stay below 30 N m, well inside the +-60 N m limits.
# links.1.length ~ N(0.5, 0.005) m puts a length <= 0 at 100 standard deviations (allowed);
# with mode worst-case, the normal input is cut to the central box of probability 0.999.
name: three-link
system:
  kind: planar-serial
  gravity: 9.81
  links:
    - {length: 0.6, mass: 1.0}
    - {length: 0.5, mass: 0.8}
    - {length: 0.4, mass: 0.5}
  payload_mass: 0.5
  joint_damping: [0.0, 0.0, 0.0]
uncertainty:
  order: 3
  collocation: {factor: 3}
  parameters:
    payload_mass: {distribution: uniform, low: 0.3, high: 0.7}
    links.1.length: {distribution: normal, mean: 0.5, std: 0.005}
task:
  duration: 2.0
  q0: [pi/4, -pi/6, -pi/6]
  qd0: [0, 0, 0]
  qf: [-pi/4, pi/6, pi/6]
  qdf: [0, 0, 0]
  time_points: 101
controls:
  degree: 3
  control_points: 12
  torque_limits: [[-40, 40], [-20, 20], [-10, 10]]
environment:
  wall: {point: [0, 0], normal: [1, 0]}
  obstacles:
    - {shape: circle, center: [1.35, 0.05], radius: 0.1}
objective:
  effort: 1.0
constraints:
  sigma_factor: 1.0
  mode: worst-case
  coverage: 0.999

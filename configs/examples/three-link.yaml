# A ceiling-mounted 3-link arm under gravity swings an uncertain payload (uniform) from one
# side of its mount to the other, round a pipe; the middle link's length is
# uncertain too (normal). Planned for the worst case over the gPC surrogate's support.
#
# Why this task (measured when it was chosen):
# - The arm works hanging below its mount, every link below the horizontal, where gravity
#   is restoring. From a pose above the horizontal an open-loop torque plan is unstable
#   (deviations grow about e^(3.8 t) over the 2 s): the terminal state is ~1e3 times more
#   sensitive to the first torque control points than to the last, and SLSQP creeps
#   without converging from any start.
# - Viscous joint damping (gearboxes) of 2 / 1 / 0.5 N m s/rad. Undamped, the effort
#   optimum is a nearly ballistic swing of a triple pendulum whose end state is chaotic in
#   the torques and the payload: none of the 5 built-in starts converges; with half this
#   damping one does, and the order-3 surrogate of its plan misses by 0.4 m. Damped as
#   here, the first start converges in 48 iterations (3 of the 5 do).
# - The pipe (circle r = 0.12 m at (0.25, -1.5) m) cuts the tip path of the unobstructed
#   optimum by 0.09 m: the deterministic optimum touches it, carrying the payload round its
#   top. It clears the start pose by 0.17 m and the target pose by 0.61 m. The ceiling
#   (y <= 0) is the mount's half-plane. Holding the start pose takes 10.6 / 1.0 / 0.8 N m; the
#   plans stay well inside the per-joint limits.
# - links.1.length ~ N(0.5, 0.005) m puts a length <= 0 at 100 standard deviations
#   (allowed); with mode worst-case the normal input is cut to the central box holding
#   0.999 of the probability (+-3.29 std), so certify's random systems fall outside that
#   box about once in a thousand: those are not covered by the worst case.
# - numerics.max_step 0.02 s (one DOP853 step per grid interval, 108 in all) keeps the
#   planner's trajectories within 1e-8 m of the adaptive reference at 0.57 times the cost
#   of the default duration/200; solver.tolerance 1e-6 stops SLSQP once the effort has
#   settled (1e-8 triples the uncertain iterations, 49 instead of 17, for a 0.003 % lower
#   effort). Both default, the solve still converges, in about twice the time.
name: three-link
system:
  kind: planar-serial
  gravity: 9.81
  links:
    - {length: 0.6, mass: 1.0}
    - {length: 0.5, mass: 0.8}
    - {length: 0.4, mass: 0.5}
  payload_mass: 0.5
  joint_damping: [2.0, 1.0, 0.5]
uncertainty:
  order: 3
  collocation: {factor: 3}
  parameters:
    payload_mass: {distribution: uniform, low: 0.3, high: 0.7}
    links.1.length: {distribution: normal, mean: 0.5, std: 0.005}
task:
  duration: 2.0
  q0: [-pi/4, -pi/6, -pi/6]
  qd0: [0, 0, 0]
  qf: [-3*pi/4, pi/6, pi/6]
  qdf: [0, 0, 0]
  time_points: 101
controls:
  degree: 3
  control_points: 12
  torque_limits: [[-40, 40], [-20, 20], [-10, 10]]
environment:
  wall: {point: [0, 0], normal: [0, -1]}
  obstacles:
    - {shape: circle, center: [0.25, -1.5], radius: 0.12}
objective:
  effort: 1.0
constraints:
  sigma_factor: 1.0
  mode: worst-case
  coverage: 0.999
solver:
  tolerance: 1.0e-6
numerics:
  max_step: 0.02

# neither qf nor a target
# expect: task: required key is missing: give qf \(the final joint angles, rad\) or, for a URDF robot, target
# line: 10
name: bad-example
system:
  gravity: 1.0
  links:
    - {length: 1.0, mass: 1.0}
    - {length: 1.0, mass: 1.0}
task:  # <-
  duration: 1.5
  q0: [pi/6, pi/6]

# derived collision spheres of a URDF whose mesh is missing
# expect: system\.urdf: cannot load the collision geometry \(meshes\) of .*missing-mesh\.urdf: .*give the collision spheres explicitly \(system\.collision\)
# line: 7
name: bad-example
system:
  kind: urdf
  urdf: ../urdf-problems/missing-mesh.urdf  # <-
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

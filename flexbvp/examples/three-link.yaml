# yaml-language-server: $schema=../config/problem.schema.json
# A three-link arm in a horizontal plane: a rigid aluminium tube at the base and two flexible
# aluminium strips, the tip tracing a full circle of radius 0.2 m (x and y both constrained,
# so one joint is redundant) while the elastic deflection is minimised.
#
# The strips are 20 mm tall and 4 mm thick: stiff against gravity (which acts out of the plane
# and is not modelled), flexible in the plane of motion, I = b h^3 / 12 about the weak axis.
# First clamped natural frequencies: about 14.4 rad/s (link 2) and 20.8 rad/s (link 3).
# Control weight and tolerance are set for a solve of about three minutes on 2 cores (after a
# one-time code generation of about 90 s): the boundary
# problem has 36 components, and at R = 1e-6 and tol 1e-6 its mesh needs more memory than a
# 24 GB machine has (the solver then reports that and stops, exit 1).
# The path parameter a(t) = pi (1 - cos(pi t / 4)) runs from 0 to 2 pi and starts and ends at
# rest, so the arm starts at rest on the path.
name: three-link
robot:
  gravity: 0.0
  links:
    - length: 1.0                 # rigid: a 20 mm square tube
      density: 2710.0
      area: 2.0e-4
      flexible: false
    - length: 1.2
      density: 2710.0
      area: "0.02*0.004"          # 20 mm x 4 mm strip
      flexible: true
      youngs_modulus: "71e9"
      second_moment: "0.02*0.004**3/12"
      modes: 3
    - length: 1.0
      density: 2710.0
      area: "0.02*0.004"
      flexible: true
      youngs_modulus: "71e9"
      second_moment: "0.02*0.004**3/12"
      modes: 3
  payload: {mass: 0.05, inertia: 0.0}   # a 50 g tool
task:
  t_final: 4.0
  # circle of radius 0.2 m about (2.2, 1.0), starting at (2.4, 1.0)
  tip:
    x: "2.2 + 0.2*cos(pi*(1 - cos(pi*t/4)))"
    y: "1.0 + 0.2*sin(pi*(1 - cos(pi*t/4)))"
  tip_point: rigid
  redundant_joints: [1]
initial:
  theta: [0.2, 0.9708, -1.4797]   # on the path to 1e-4 m; projected exactly at t = 0
  consistency: project
objective:
  kind: deflection
  C: identity
  R: 1.0e-3
solver:
  tol: 1.0e-4

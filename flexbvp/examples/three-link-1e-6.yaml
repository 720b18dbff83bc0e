# yaml-language-server: $schema=../config/problem.schema.json
# A three-link arm in a horizontal plane at the paper's settings (R = 1e-6, tol = 1e-6): a rigid
# aluminium tube at the base and two flexible aluminium strips of two modes each, the tip
# tracing a full circle of radius 0.2 m (x and y both constrained, so joint 1 is redundant)
# while the elastic deflection is minimised.
#
# The strips are 20 mm tall and 4 mm thick: stiff against gravity (which acts out of the plane
# and is not modelled), flexible in the plane of motion, I = b h^3 / 12 about the weak axis.
# First clamped natural frequencies of each strip: about 20.8 and 130 rad/s. The boundary
# problem has 28 components; at tol 1e-6 its last mesh has about 23000 nodes, and the solve
# takes two to three minutes on 2 cores (README, "Benchmarks").
#
# The elbow (joint 3) stays bent along the optimum: the dependent joints can follow the circle
# throughout. (The `three-link` example's optimum at R = 1e-6 stretches its elbow straight,
# a configuration the reduced dynamics cannot pass; that example is solved at R = 1e-3.)
# The path parameter a(t) = pi (1 - cos(pi t / 4)) runs from 0 to 2 pi and starts and ends at
# rest, so the arm starts at rest on the path.
name: three-link-1e-6
robot:
  gravity: 0.0
  links:
    - length: 1.0                 # rigid: a 20 mm square tube
      density: 2710.0
      area: 2.0e-4
      flexible: false
    - length: 1.0
      density: 2710.0
      area: "0.02*0.004"          # 20 mm x 4 mm strip
      flexible: true
      youngs_modulus: "71e9"
      second_moment: "0.02*0.004**3/12"
      modes: 2
    - length: 1.0
      density: 2710.0
      area: "0.02*0.004"
      flexible: true
      youngs_modulus: "71e9"
      second_moment: "0.02*0.004**3/12"
      modes: 2
task:
  t_final: 4.0
  # circle of radius 0.2 m about (1.35, 0.9), starting at (1.55, 0.9)
  tip:
    x: "1.35 + 0.2*cos(pi*(1 - cos(pi*t/4)))"
    y: "0.9 + 0.2*sin(pi*(1 - cos(pi*t/4)))"
  tip_point: rigid
  redundant_joints: [1]
initial:
  theta: [0.5, -1.1041, 2.3261]   # on the path to 1e-4 m; projected exactly at t = 0
  consistency: project
objective:
  kind: deflection
  C: identity
  R: 1.0e-6                       # the paper's settings
solver:
  tol: 1.0e-6

# yaml-language-server: $schema=../config/problem.schema.json
# A four-link arm in a horizontal plane at the paper's settings (R = 1e-6, tol = 1e-6): a rigid
# aluminium tube at the base and three flexible aluminium strips of two modes each, the tip
# tracing a full circle of radius 0.2 m in x and y while the elastic deflection is minimised.
# Four joints for a two-dimensional task: joints 1 and 2 are redundant (u = [theta1'',
# theta2'']), joints 3 and 4 follow the path.
#
# The strips are 20 mm tall and 4 mm thick (stiff out of the plane, where gravity acts and is
# not modelled; flexible in it), I = b h^3 / 12 about the weak axis; first clamped natural
# frequencies of each strip about 20.8 and 130 rad/s. The boundary problem has 40 components;
# at tol 1e-6 its last mesh has about 20000 nodes, and the solve takes some minutes on 2 cores
# (README, "Benchmarks"). The circle lies well inside the reach (4 m), and along the optimum
# the dependent joints can follow it throughout.
# The path parameter a(t) = pi (1 - cos(pi t / 4)) runs from 0 to 2 pi and starts and ends at
# rest, so the arm starts at rest on the path.
name: four-link
robot:
  gravity: 0.0
  links:
    - length: 1.0                 # rigid: a 20 mm square tube
      density: 2710.0
      area: 2.0e-4
      flexible: false
    - &strip
      length: 1.0
      density: 2710.0
      area: "0.02*0.004"          # 20 mm x 4 mm strip
      flexible: true
      youngs_modulus: "71e9"
      second_moment: "0.02*0.004**3/12"
      modes: 2
    - *strip
    - *strip
task:
  t_final: 4.0
  # circle of radius 0.2 m about (1.8, 1.2), starting at (2.0, 1.2)
  tip:
    x: "1.8 + 0.2*cos(pi*(1 - cos(pi*t/4)))"
    y: "1.2 + 0.2*sin(pi*(1 - cos(pi*t/4)))"
  tip_point: rigid
  redundant_joints: [1, 2]
initial:
  theta: [0.5, 0.2, -1.8766, 2.7739]   # on the path to 1e-4 m; projected exactly at t = 0
  consistency: project
objective:
  kind: deflection
  C: identity
  R: 1.0e-6                       # the paper's settings
solver:
  tol: 1.0e-6

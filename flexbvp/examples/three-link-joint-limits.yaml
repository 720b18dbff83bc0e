# yaml-language-server: $schema=../config/problem.schema.json
# The three-link circle (`flexbvp example three-link`: a rigid tube and two flexible strips,
# the tip tracing a circle of radius 0.2 m, minimum elastic deflection) with a range on the
# elbow, joint 3.
#
# On the starting elbow branch (theta_3(0) = -1.4797 rad) the deflection cost keeps falling as
# the elbow stretches towards straight (theta_3 -> 0, cos theta_3 -> 1), where the arm is
# singular: without a range the optimum on this branch does not exist, and a solver returns a
# local minimum that depends on where it stopped. The range theta_3 <= -1.2 rad keeps the elbow
# bent; the optimum then has a true minimum, at which the elbow reaches the bound at t_final
# (the limit touches at the end, not on an arc). An independent direct method
# (benchmarks/bench_limits.py, CasADi + IPOPT, Hermite-Simpson on 400 and 800 intervals,
# Richardson extrapolated) gives the cost 0.002047942741 (tests/data/limits_reference.json,
# case three-link-elbow). flexbvp solve gives 0.0020479431 (1.6e-7 relative), theta_3 at most
# -1.200004 rad, touching at t_final; measured at 48 min wall and 4.7 GB on two cores shared
# with other work (the problem without the range, solved first, took 22 min of it).
#
# Robot, task, start, objective and solver settings are those of the three-link example.
name: three-link-joint-limits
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
limits:
  # rad: joints 1 and 2 free; the elbow (joint 3) at most -1.2, i.e. kept bent
  joint_angle: [null, null, [null, -1.2]]

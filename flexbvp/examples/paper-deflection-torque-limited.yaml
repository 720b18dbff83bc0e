# yaml-language-server: $schema=../config/problem.schema.json
# The paper's problem 1 (paper-deflection: two-link arm, rigid link 1, flexible link 2, tip on
# x = 2 cos(t), minimum elastic deflection J1) with a drive that cannot give the torque the
# unconstrained optimum asks of it.
#
# The unconstrained optimum (flexbvp solve of paper-deflection, summary.json
# metrics.max_abs_torque) peaks at |tau_1| = 70.1625 N m on joint 1 and 0.926 N m on joint 2,
# so joint 1 is the one to limit. The bound below is 0.8 of that peak, 56.13 N m: the limit
# binds on two arcs, about [0.633, 0.685] s and [0.736, 0.800] s, and J1 + control cost rises
# from 0.0018832 to 0.0018929. An independent direct method (benchmarks/bench_limits.py,
# CasADi + IPOPT, Hermite-Simpson on 800 and 1600 intervals, Richardson extrapolated) gives
# 0.001892915435 for the same bound (tests/data/limits_reference.json, case p1-torque-0.8).
#
# Everything else, and what the paper leaves out (t_final, the section area, the model), is as
# in `flexbvp example paper-deflection`.
name: paper-deflection-torque-limited
robot:
  gravity: 0.0                    # horizontal plane
  links:
    - length: 2.0                 # m
      density: 2710.0             # kg/m^3 (aluminium)
      area: "sqrt(12*50e-12)"     # m^2, square section with I = 50e-12 m^4
      flexible: false
    - length: 4.0
      density: 2710.0
      area: "sqrt(12*50e-12)"
      flexible: true
      youngs_modulus: "71e9"      # Pa
      second_moment: "50e-12"     # m^4
      modes: 2
      damping_ratio: 0.0
  payload: {mass: 0.0, inertia: 0.0}
task:
  t_final: 2.0                    # s (not in the paper, see above)
  tip: {x: "2*cos(t)"}            # eq. (24); y is free, so the arm has one redundant joint
  tip_point: rigid                # the paper constrains the rigid tip, eq. (6)
  redundant_joints: [1]           # u = theta1'' (eq. 11)
initial:
  theta: ["pi/3", 0.27]           # rad, as published; theta2 is projected onto the task
  theta_dot: [0.0, 0.0]
  phi: 0.0
  phi_dot: 0.0
  consistency: project
objective:
  kind: deflection                # Q = diag(0, 0, C, 0), eq. (14)
  C: identity
  R: 1.0e-6                       # small, so that it does not shape the optimum
limits:
  # N m: |tau_1| <= 0.8 x 70.16249804 (the unconstrained optimum's peak); joint 2 unlimited
  torque: [56.12999843026144, null]

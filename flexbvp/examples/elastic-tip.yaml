# yaml-language-server: $schema=../config/problem.schema.json
# The paper's problem 1 with the true, deflected tip on the path: task.tip_point: elastic
# constrains h(theta, Phi), the end of the bent link 2, instead of the rigid kinematics h(theta)
# of eq. (6). Eq. (9) then involves Phi'' as well (J's Phi columns are no longer zero), and is
# still linear in the accelerations. With the rigid tip on the path the real tip misses it by
# the deflection; with this file it follows x(t) to the solver's tolerance.
#
# Everything else is paper-deflection (tip path x = 2 cos t, eq. 24; t_final = 2 s), at
# R = 1e-4.
name: elastic-tip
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
  t_final: 2.0                    # s
  tip: {x: "2*cos(t)"}            # eq. (24)
  tip_point: elastic              # the deflected tip h(theta, Phi) follows the path
  redundant_joints: [1]           # u = theta1''
initial:
  theta: ["pi/3", 0.27]           # rad; theta2 is projected onto the task
  theta_dot: [0.0, 0.0]
  phi: 0.0
  phi_dot: 0.0
  consistency: project
objective:
  kind: deflection                # Q = diag(0, 0, C, 0), eq. (14)
  C: identity
  R: 1.0e-4

# The paper's arm (problem 1, minimum elastic deflection) brought to rest: its tip moves along
# x from 2 m to 1.5 m on a smooth path in 4 s and stops there, with the elastic coordinates and
# every joint rate zero at t_final. The paper leaves the final state free (lambda(tf) = 0,
# eq. 23), and its optimum leaves the flexible link vibrating after the motion; here
# final: fixes theta_dot, phi and phi_dot at t_final (their costates are then free).
#
# - x(t) = 2 - 0.25 (1 - cos(pi t / 4)): starts and ends with zero velocity, so the tip can be
#   at rest at both ends.
# - theta_dot of link 2 at t_final follows from the task once theta_dot_1 is zero (the tip's
#   velocity X'(tf) = 0): flexbvp drops it as fixed already and says so.
# - R = 1e-4: the control term is then about half the cost; R = 1e-6 converges too (about a
#   minute, see the README).
# The rest of the arm, the start and the model are those of paper-deflection.
name: rest-to-rest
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
  t_final: 4.0                    # s
  tip: {x: "2 - 0.25*(1 - cos(pi*t/4))"}   # from 2 m to 1.5 m, at rest at both ends
  tip_point: rigid                # the rigid tip, eq. (6), as in the paper
  redundant_joints: [1]           # u = theta1''
initial:
  theta: ["pi/3", 0.27]           # rad, as the paper; theta2 is projected onto the task
  theta_dot: [0.0, 0.0]
  phi: 0.0
  phi_dot: 0.0
  consistency: project
final:                            # at rest at t_final
  theta_dot: [0.0, 0.0]           # rad/s (theta_dot_2 is implied by the task)
  phi: 0.0                        # m
  phi_dot: 0.0                    # m/s
objective:
  kind: deflection                # Q = diag(0, 0, C, 0), eq. (14)
  C: identity
  R: 1.0e-4
output:
  residual_periods: 5             # free vibration after t_final, joints braked, in periods

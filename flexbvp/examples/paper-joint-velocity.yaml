# yaml-language-server: $schema=../config/problem.schema.json
# Problem 2 of Homaei & Keshmiri, "Optimal Path Planning for Flexible Redundant Robot
# Manipulators": the same arm and tip path as problem 1, minimising the joint velocities,
# J2 = integral of theta_dot^T C theta_dot dt (eq. 15). The paper reports J2 = 0.0959.
#
# What the paper leaves out, and what this file fixes (docs/model.md, "The paper's example"):
# - t_final: not stated. With 2 s this problem gives the published J2 = 0.0959; its optimum
#   does not depend on the flexible model at all (the cost and the task constraint involve
#   only theta), so it pins t_final down for both problems.
# - the cross-section area: not stated. A = sqrt(12 I) = 2.449e-5 m^2, a square section with
#   the given I = 50e-12 m^4, for both links.
# - the model: 2 clamped-free assumed modes on link 2 (normalised to a unit tip value), a
#   horizontal plane (no gravity), no damping.
# - theta2(0) = 0.27 puts the rigid tip 3.6 mm off x(0) = 2; `consistency: project` moves it
#   onto the path (theta2(0) = 0.270919) and says so on stderr.
name: paper-joint-velocity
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
  tip: {x: "2*cos(t)"}            # eq. (24)
  tip_point: rigid                # eq. (6)
  redundant_joints: [1]           # u = theta1'' (eq. 11)
initial:
  theta: ["pi/3", 0.27]           # rad, as published; theta2 is projected onto the task
  theta_dot: [0.0, 0.0]
  phi: 0.0
  phi_dot: 0.0
  consistency: project
objective:
  kind: joint_velocity            # Q = diag(0, C, 0, 0), eq. (15)
  C: identity
  R: 1.0e-6

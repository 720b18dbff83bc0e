# yaml-language-server: $schema=../config/problem.schema.json
# The fastest motion of the paper's arm along the paper's path, rest to rest, under joint torque
# bounds (the problem of Eisler et al., whom the paper cites): the tip on x = 2 cos(2 s) for the
# path parameter s from 0 to 1 (the paper's x = 2 cos(t) on [0, 2] at s = t / 2), the timing law
# s(t) and the final time chosen by the planner (docs/minimum-time.md).
#
# - objective kind time: cost t_final + R * integral of (u^2 + s_ddot^2) dt (R_s = R, also the
#   default). R = 1e-4 regularises the bang-bang control that the pure minimum-time problem
#   has; at the optimum the term is 0.18 of the cost 0.746, the rest is t_final.
# - the bounds |tau_1| <= 80 N m, |tau_2| <= 5 N m cut the optimum without them (whose peaks are
#   115.6 N m and 7.29 N m), so both bind on arcs.
# - rest to rest: s_dot = 0 at both ends, every joint rate and elastic coordinate zero at
#   t_final (theta_dot_2 follows from the task); theta_1 is free at the end.
# - t_final in [0.5, 10] s, solved from the guess 1 s (the direct method starts at 2 s; from
#   there the first fixed-time problem of this search is much slower to solve).
# - s_dot >= 0 (the motion never runs backwards): without it the fastest motion overshoots
#   s = 1 just before its end, so the search solves it again with the limit (docs/minimum-time.md).
# The independent direct method (benchmarks/bench_min_time.py, CasADi: Hermite-Simpson with
# free final time, Richardson over three meshes; tests/data/min_time_reference.json) finds
# tau_2 on +5 and on -5 on two arcs, tau_1 on -80 on a final arc, and s_dot = 0 on a short
# final arc; tests/test_minimum_time.py compares this file's solve with it, and
# benchmarks/results/min_time.md (python benchmarks/bench_min_time.py --indirect) lists both.
# The elastic coordinates reach 0.45 and 0.56 m, beyond the linear model's range: a numerical
# benchmark, not a motion to run on the arm.
# The rest of the arm, the start and the model are those of paper-deflection.
name: minimum-time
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
  t_final: free                   # chosen by the planner ...
  t_final_range: [0.5, 10.0]      # s, ... in this range
  t_final_guess: 1.0              # s, where the search starts
  tip: {x: "2*cos(2*s)"}          # the paper's path in s in [0, 1]; y is free
  s_dot: [0.0, 0.0]               # 1/s: at rest on the path at both ends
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
  kind: time                      # Q = 0, cost t_final + integral of (u^T R u + R_s s_ddot^2)
  R: 1.0e-4
  R_s: 1.0e-4                     # the weight of s_ddot^2: R, as the reference
limits:
  torque: [80.0, 5.0]             # N m: |tau_1| <= 80, |tau_2| <= 5

# A sweep (docs/sweep.md): how the starting configuration of the paper's arm changes the
# smallest elastic deflection J1 it can achieve on the same tip path (problem 1, eq. 14).
#
# theta1(0) is varied; theta2(0) is not: `initial.consistency: project` (the example's default,
# docs/problem-file.md) moves it onto the path x(0) = 2 for every theta1(0), by Newton's method
# from the given 0.27 (the nearest branch), and each point's summary.json records the change.
# Some starting configurations let the arm follow the path with far less vibration than others:
# results.csv and figures/J_deflection.png show by how much.
#
#   flexbvp example sweep-initial-configuration > sweep.yaml
#   flexbvp sweep sweep.yaml -o results/initial-configuration --workers 2
name: sweep-initial-configuration
base: paper-deflection            # a problem file beside this one, or a built-in example
vary:
  initial.theta[0]: {start: 0.6, stop: 1.6, num: 11}   # rad; the paper's pi/3 = 1.047 is inside
mode: grid
neighbours: true                  # each point starts from its converged neighbour

# A sweep (docs/sweep.md): what a weaker drive on joint 1 costs the paper's problem 1 (minimum
# elastic deflection, tip on x = 2 cos(t)), from a bound the optimum never reaches down to
# 0.01 N m, 0.014 % of the unconstrained peak.
#
# The base is the example paper-deflection-torque-limited (|tau_1| <= 56.13 N m, 0.8 of the
# unconstrained optimum's peak of 70.16 N m); its bound limits.torque[0] is varied here. At
# 80 N m the limit is slack and the unconstrained optimum is returned unchanged; below the
# peak the cost rises as the bound tightens, 480-fold at 1 N m, and levels off toward the cost
# of the one motion along the path with tau_1 held at zero (about 709-fold;
# benchmarks/unactuated_motion.py integrates it). That motion keeps every bound, so no bound on
# joint 1 is too tight to be met: the edge of the feasible bounds is at zero, and the last
# points approach that motion's cost to first order in the bound. (A bound that is too tight,
# on another limit, ends with exit 1 and the least-violating plan, docs/solver.md.) Measured in
# benchmarks/results/torque_sweep.md.
#
#   flexbvp example sweep-torque-limit > sweep.yaml
#   flexbvp sweep sweep.yaml -o results/torque-limit --workers 2
#   python benchmarks/torque_sweep.py results/torque-limit     # the figure and the table
name: sweep-torque-limit
base: paper-deflection-torque-limited   # a problem file beside this one, or a built-in example
vary:
  # N m, loose to tight; 56.13 and 42.10 are 0.8 and 0.6 of the unconstrained peak, the
  # bounds at which an independent direct method gives the optimum (benchmarks/torque_sweep.py)
  limits.torque[0]: [80, 60, 56.12999843026144, 45, 42.097498822696075, 30, 20, 12, 7, 3.5, 2,
                     1, 0.5, 0.25, 0.1, 0.05, 0.02, 0.01]
mode: grid
# every point from a cold start, as benchmarks/results/torque_sweep.md was measured; a start
# from the neighbour's limited plan (docs/sweep.md) is measured in benchmarks/results/sweep_limits.md
neighbours: false

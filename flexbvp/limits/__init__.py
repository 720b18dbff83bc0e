"""The problem's limits (``limits:``, docs/problem-file.md) away from the solve itself.

- :mod:`~flexbvp.limits.feasibility` -- the checks before a solve: bounds that make sense, a
  start inside them, a path the rigid arm can follow inside the joint ranges;
- :mod:`~flexbvp.limits.activity` -- what a result did with them: per limit the bound, the
  largest value reached, the largest violation and the arcs where it is active.

How the solve keeps to them is :mod:`flexbvp.ocp.limits` (the necessary conditions with the
limits) and :mod:`flexbvp.search.limited` (the path that tightens them); docs/solver.md.
"""

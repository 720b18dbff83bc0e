"""Ways into a non-convex problem, and the choice among what they find (docs/solver.md).

- :mod:`~flexbvp.search.guards` -- continuation steps that stay on a branch of minima;
- :mod:`~flexbvp.search.strategy` -- several paths (continuation, small steps, direct starts,
  shooting), the distinct extremals they find, and the cheapest minimum among them;
- :mod:`~flexbvp.search.background` -- a computation (a direct start) run in a forked process
  meanwhile;
- :mod:`~flexbvp.search.homotopy` -- continuation in any numeric field of the problem, from a
  start problem that solves to the one asked (``solver.homotopy``, docs/problem-file.md).

The package imports none of them itself: :mod:`flexbvp.planner` uses ``strategy``, and
``homotopy`` builds on the planner, so importing them here would make a cycle.
"""

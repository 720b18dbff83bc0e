"""How a problem is solved: the search over several paths and the choice among what they find
(docs/solver.md, "The solve at a glance").

- :mod:`~flexbvp.search.solve` -- ``flexbvp.solve``: every path, in order;
- :mod:`~flexbvp.search.loop` -- the loop over paths and the paths on the asked problem;
- :mod:`~flexbvp.search.state` -- what the search knows: the extremals, failures, notes, work;
- :mod:`~flexbvp.search.paths`, :mod:`~flexbvp.search.direct_path` -- the paths themselves;
- :mod:`~flexbvp.search.modes`, :mod:`~flexbvp.search.automatic`,
  :mod:`~flexbvp.search.homotopy` -- the paths through a neighbouring problem;
- :mod:`~flexbvp.search.guards`, :mod:`~flexbvp.search.final_values`,
  :mod:`~flexbvp.search.background`, :mod:`~flexbvp.search.alternatives` -- what they use.

The package imports none of them itself, so that importing one module runs only what it needs.
"""

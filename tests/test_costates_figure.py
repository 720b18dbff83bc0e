"""The costates figure says what its curves are: an extremal's costates, or, for a direct plan
(flexbvp.direct_plan: the direct method's controls, its costate estimates carried along for
information only), those estimates (docs/outputs.md, ``figures/``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flexbvp import load_example
from flexbvp.config.schema import Limits
from flexbvp.direct import solve_direct, start_point, uniform_mesh
from flexbvp.direct_plan import direct_plan_solution
from flexbvp.planner import build
from flexbvp.plots import draw_figure
from flexbvp.solution import SolverStats

NOTE = "the direct method's estimates, for information"


@pytest.fixture(scope="module")
def direct_plan():
    """A direct plan of problem 1 under |tau_1| <= 56.13 N m (0.8 of its unconstrained peak),
    on a coarse mesh: what the figure draws does not depend on how good the plan is."""
    problem = dataclasses.replace(
        load_example("paper-deflection"), limits=Limits(torque=(56.13, None))
    )
    planning = build(problem)
    t = uniform_mesh(planning.ocp.t_final, 40)
    direct = solve_direct(
        planning.ocp, t, *start_point(planning, t, "coasting"), limits=planning.ocp.items
    )
    assert direct.success, direct.message
    return direct_plan_solution(
        planning,
        direct.t,
        direct.x,
        direct.u,
        direct.costates(),
        stats=SolverStats("direct", 0.0, direct.t.size, direct.iterations, np.nan, 0),
        success=False,
        status=11,
        message="a direct plan",
    )


def test_the_costates_of_a_direct_plan_are_labelled_its_estimates(direct_plan):
    title = draw_figure(direct_plan, "costates")._suptitle.get_text()
    assert title.startswith("Costates λ") and NOTE in title


def test_the_costates_of_an_extremal_are_not(paper_deflection):
    title = draw_figure(paper_deflection, "costates")._suptitle.get_text()
    assert title.startswith("Costates λ") and NOTE not in title

"""The start from fewer modes (flexbvp.search.modes): the embedding, the rungs, the path.

Oracles: the clamped-free eigenfunctions are fixed by the beam alone (the first k of them do not
depend on how many are kept), with the closed-form modal mass ``mu L / 4`` and stiffness
``EI beta^4 L / 4`` of a mode normalised to ``phi(L) = 1`` (Blevins, "Formulas for Natural
Frequency and Mode Shape", Table 8-1: ``|phi(L)| = 2`` and ``int phi^2 = L``); the Lagrangian of
an arm whose left-out modal coordinates and rates are zero is the Lagrangian of the arm without
them, term by term, so its mass matrix, velocity terms, tips and cost restricted to the kept
coordinates are the fewer-mode arm's, to round-off.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

from flexbvp import ConfigError, SolveOptions, build, load_example, parse_problem, solve
from flexbvp.model.arm import Arm
from flexbvp.model.links import cantilever_roots, link_properties
from flexbvp.search.modes import (
    embed,
    fewest_modes,
    halfway,
    kept_indices,
    wanted,
    with_modes,
)


def stiffened(modes: int, discretization: str = "modes"):
    """The paper's problem 1 with geometric stiffening on link 2 and ``modes`` modes."""
    document = load_example("paper-deflection").to_dict()
    link = document["robot"]["links"][1]
    link.update(modes=modes, geometric_stiffening=True, discretization=discretization)
    if discretization == "fem":
        link["elements"] = 8
    document["initial"]["phi"] = document["initial"]["phi_dot"] = 0.0
    document["objective"]["C"] = "identity"
    return parse_problem(document, source=f"stiffened, {modes} modes")


def test_the_path_starts_from_two_modes_and_halves_a_step_that_fails():
    assert fewest_modes((0, 6)) == (0, 2)
    assert fewest_modes((1, 0, 3)) == (1, 0, 2)
    assert halfway((0, 2), (0, 6)) == (0, 4)
    assert halfway((0, 2), (0, 8)) == (0, 5)
    assert halfway((0, 2), (0, 4)) == (0, 3)
    # a link within one mode of the target takes its last step with the others
    assert halfway((2, 2), (3, 6)) == (3, 4)
    # a step of one mode per link is not halved
    assert halfway((0, 2), (0, 3)) == (0, 2)
    assert halfway((2, 2), (3, 3)) == (2, 2)


@pytest.mark.parametrize("discretization", ["modes", "fem"])
def test_the_first_modes_are_the_same_functions_whatever_the_number_kept(discretization):
    few = link_properties(stiffened(2, discretization).robot.links[1])
    many = link_properties(stiffened(6, discretization).robot.links[1])
    for name in (
        "modal_mass",
        "modal_stiffness",
        "foreshortening",
        "foreshortening_mass",
        "foreshortening_moment",
    ):
        small, large = getattr(few, name), getattr(many, name)
        assert_allclose(large[:2, :2], small, rtol=1e-12, atol=1e-12 * np.max(np.abs(large)))
    for name in ("shape_integral", "moment_integral", "tip_value", "tip_slope"):
        assert_allclose(getattr(many, name)[:2], getattr(few, name), rtol=1e-12)
    if discretization == "modes":
        # the closed forms (module docstring): the shared block is the cantilever's own
        link = stiffened(6).robot.links[1]
        mu, length = link.mass_per_length, link.length
        beta = cantilever_roots(6) / length
        ei = link.youngs_modulus * link.second_moment
        assert_allclose(np.diag(many.modal_mass), mu * length / 4, rtol=1e-10)
        assert_allclose(np.diag(many.modal_stiffness), ei * beta**4 * length / 4, rtol=1e-9)


def test_the_embedding_puts_every_component_where_the_full_layout_has_it():
    # x = [theta (2), theta_dot (2), Phi (r), Phi_dot (r)] (docs/model.md): link 2's first two
    # of six modes are Phi_1, Phi_2, and their rates follow the six coordinates
    assert kept_indices((0, 2), (0, 6)).tolist() == [0, 1, 2, 3, 4, 5, 10, 11]
    # two flexible links of 3 and 4 modes, cut to 2 and 2
    assert kept_indices((2, 2), (3, 4)).tolist() == [0, 1, 2, 3, 4, 5, 7, 8, 11, 12, 14, 15]
    y = np.arange(16.0).reshape(16, 1) + 1.0  # [x; lambda] of the 2-mode arm, 8 + 8 rows
    full = embed(y, (0, 2), (0, 6))
    assert full.shape == (32, 1)
    assert full[:, 0].tolist() == (
        [1, 2, 3, 4, 5, 6, 0, 0, 0, 0, 7, 8, 0, 0, 0, 0]
        + [9, 10, 11, 12, 13, 14, 0, 0, 0, 0, 15, 16, 0, 0, 0, 0]
    )
    with pytest.raises(ValueError, match="rows"):
        embed(y[:10], (0, 2), (0, 6))


def test_an_embedded_state_is_the_fewer_mode_arm_restricted_to_its_coordinates():
    """Mass matrix, velocity terms and both tips of the 6-mode stiffened arm at a state whose
    modes 3 to 6 and their rates are zero equal the 2-mode arm's at the kept state."""
    few, many = Arm(stiffened(2).robot), Arm(stiffened(6).robot)
    rng = np.random.default_rng(12)
    m = 7
    x = np.vstack(
        [
            rng.uniform(-1.5, 1.5, (2, m)),  # theta
            rng.uniform(-2.0, 2.0, (2, m)),  # theta_dot
            rng.uniform(-0.2, 0.2, (2, m)),  # Phi_1, Phi_2 (m)
            rng.uniform(-0.5, 0.5, (2, m)),  # their rates
        ]
    )
    full = embed(np.vstack([x, np.zeros_like(x)]), (0, 2), (0, 6))[:16]
    kept = kept_indices((0, 2), (0, 6))
    q_few, qd_few = x[[0, 1, 4, 5]], x[[2, 3, 6, 7]]
    q_many, qd_many = full[[0, 1, *range(4, 10)]], full[[2, 3, *range(10, 16)]]
    mass_few, forcing_few = few.dynamics(q_few, qd_few)
    mass_many, forcing_many = many.dynamics(q_many, qd_many)
    coordinates = [0, 1, 2, 3]  # theta_1, theta_2, Phi_1, Phi_2 among the 8 coordinates
    restricted = mass_many[np.ix_(coordinates, coordinates)]
    assert_allclose(restricted, mass_few, rtol=1e-12, atol=1e-12 * np.max(np.abs(mass_few)))
    assert_allclose(
        forcing_many[coordinates], forcing_few, rtol=1e-12, atol=1e-12 * np.max(abs(forcing_few))
    )
    tips_few, tips_many = few.kinematics(q_few, qd_few), many.kinematics(q_many, qd_many)
    for name in ("tip_rigid", "tip_elastic"):
        assert_allclose(tips_many[name], tips_few[name], rtol=1e-13, atol=1e-13)
    assert full[kept].tolist() == x.tolist()
    # the modes left out are forced by the motion: the embedded state is a guess, not a solution
    # of the full arm (the coupling M[theta, Phi_3..6] does not vanish)
    assert np.max(np.abs(mass_many[np.ix_([0, 1], [4, 5, 6, 7])])) > 1e-3 * np.max(mass_few)


def test_the_embedded_cost_is_the_fewer_mode_cost():
    """J = int x^T Q x: Q = diag(0, 0, C, 0) with C the identity (problem 1), restricted."""
    small, large = build(stiffened(2)), build(stiffened(6))
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 2.0, 5)
    y = rng.normal(size=(16, t.size))
    state_small, _ = small.ocp.running_cost(t, y, 1.0)
    state_large, _ = large.ocp.running_cost(t, embed(y, (0, 2), (0, 6)), 1.0)
    assert_allclose(state_large, state_small, rtol=1e-14)
    assert_allclose(state_small, np.sum(y[4:6] ** 2, axis=0), rtol=1e-14)


def test_the_fewer_mode_problem_keeps_the_arm_the_task_and_the_weights():
    asked = stiffened(6)
    document = asked.to_dict()
    document["initial"]["phi"] = [0.01, 0.02, 0.03, 0.0, 0.0, 0.04]
    document["objective"]["C"] = np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]).tolist()
    asked = parse_problem(document, source="weighted")
    fewer = with_modes(asked, (0, 2))
    assert fewer.robot.links[1].modes == 2 and fewer.robot.links[1].geometric_stiffening
    assert np.asarray(fewer.objective.C).tolist() == [[1.0, 0.0], [0.0, 2.0]]
    assert list(fewer.initial.phi) == [0.01, 0.02]
    assert fewer.task == asked.task and fewer.robot.links[0] == asked.robot.links[0]
    with pytest.raises(ValueError, match="cannot embed"):
        with_modes(asked, (0, 7))


def test_the_path_runs_when_asked_or_when_no_minimum_was_found_on_more_than_two_modes():
    options = SolveOptions()

    class Answer:  # what the rule looks at: success and the second-order verdict
        def __init__(self, minimum):
            self.success = True
            self.second_order = dataclasses.make_dataclass("Check", ["minimum"])(minimum)

    four, two = stiffened(4), stiffened(2)
    assert wanted(Answer(False), options, four)
    assert not wanted(Answer(True), options, four)
    assert not wanted(Answer(False), options, two)  # nothing fewer to start from
    assert wanted(Answer(True), options.replace(starts=("continuation", "modes")), four)
    assert not wanted(Answer(False), options.replace(starts=("continuation",)), four)
    assert wanted(None, options.replace(starts=("modes",)), four)


def test_modes_is_a_search_path_of_the_problem_file():
    document = stiffened(4).to_dict()
    document["solver"]["starts"] = ["modes"]
    assert parse_problem(document, source="modes").solver.starts == ("modes",)
    document["solver"]["starts"] = ["mode"]
    with pytest.raises(ConfigError, match="unknown path 'mode'"):
        parse_problem(document, source="typo")


# The 4-mode linear problem 1 (benchmarks/suite.py's deflection-modes4) by the independent direct
# method of benchmarks/direct_casadi.py (CasADi + IPOPT, Hermite-Simpson on 1600 intervals, its
# own model built from the modal numbers): cost 0.00229058, 6.3e-8 from the indirect optimum
# (benchmarks/results/direct_modes4.md).
FOUR_MODE_OPTIMUM = 0.00229058


def test_from_two_modes_the_four_mode_optimum_needs_less_work_than_the_continuation():
    """The modes path solves the 4-mode arm only at the requested R, from the 2-mode optimum
    embedded; the R-continuation from the coasting motion solves it at every step. Both reach
    the independent optimum; the work on the 4-mode arm (solves, and nodes times Newton
    iterations summed over them) is counted, not timed (measured: 2 solves against 21, and
    about half the work; the times are in benchmarks/results/modes.md)."""
    document = load_example("paper-deflection").to_dict()
    document["robot"]["links"][1]["modes"] = 4
    document["initial"]["phi"] = document["initial"]["phi_dot"] = 0.0
    document["objective"]["C"] = "identity"
    problem = parse_problem(document, source="four modes")
    options = SolveOptions.from_problem(problem)
    lines: list[str] = []
    by_modes = solve(problem, options=options.replace(starts=("modes",)), progress=lines.append)
    continued = solve(problem, options=options.replace(starts=("continuation",)))
    for solution in (by_modes, continued):
        assert solution.success, solution.message
        assert solution.cost["total"] == pytest.approx(FOUR_MODE_OPTIMUM, rel=1e-5)
        assert solution.second_order.minimum
    (found,) = by_modes.extremals
    assert found["how"] == "start from fewer modes (2 modes on link 2 to 4 modes on link 2)"
    assert found["chosen"] and found["second_order"] == "local minimum"
    on_four = [step for step in by_modes.stats.steps if step["modes"] == [0, 4]]
    on_two = [step for step in by_modes.stats.steps if step["modes"] == [0, 2]]
    assert on_two and on_four and len(on_two) + len(on_four) == len(by_modes.stats.steps)
    assert all(step["R_scale"] == 1.0 for step in on_four)  # no continuation on 4 modes

    def work(steps):
        return sum(step["nodes"] * step["iterations"] for step in steps)

    assert len(on_four) < len(continued.stats.steps) / 4
    assert work(on_four) < work(continued.stats.steps)
    assert any("refined at the requested R from 2 modes" in line for line in lines)


def test_a_path_stopped_below_the_asked_modes_returns_the_asked_problem_not_the_rung():
    """Out of time at the bottom rung: the answer is still a solution (not converged) of the
    asked 4-mode problem, by its own R-continuation, and a warning says where the path stopped;
    a 2-mode trajectory in its place would be another problem's."""
    problem = stiffened(4)
    options = SolveOptions.from_problem(problem).replace(starts=("modes",), time_limit=1e-3)
    solution = solve(problem, options=options)
    assert not solution.success
    assert solution.arm.num_elastic == 4
    assert solution.y_mesh.shape[0] == 2 * 2 * (2 + 4)
    assert any(
        "start from fewer modes" in w and "stopped: 2 modes on link 2 did not converge" in w
        for w in solution.warnings
    )

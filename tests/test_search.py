"""The search for the best minimum (flexbvp.search): guarded continuation, several paths.

References: the payload case's optimum, 4.5372e-3, and the soft link's, 7.5675e-3, are those of an
independent direct transcription (reduced coordinates, trapezoidal rule, IPOPT, Richardson
extrapolation over N = 800 and 1600) reported with the robust-solving issue; the paper's
J1 = 1.43871e-3 and J2 = 0.0959191 are this project's published reproduction (README), itself
cross-checked by the direct transcription of tests/test_direct_transcription.py.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from flexbvp import SolveOptions, build, load_example, parse_problem, solve
from flexbvp.search.guards import MinimumBranchGuard, second_order_check, state_cost
from flexbvp.solvers.continuation import ContinuationSettings, StepCandidate, continuation

PAYLOAD_OPTIMUM = 4.5372e-3


def payload_problem():
    paper = load_example("paper-deflection")
    payload = dataclasses.replace(paper.robot.payload, mass=0.05, inertia=1e-4)
    return dataclasses.replace(
        paper, name="payload", robot=dataclasses.replace(paper.robot, payload=payload)
    )


@pytest.fixture(scope="module")
def payload_solution():
    # the guarded R-continuation alone: the default search runs the direct starts first, and
    # returns their refinement when it is the same minimum
    problem = payload_problem()
    options = SolveOptions.from_problem(problem).replace(starts=("continuation",))
    started = time.perf_counter()
    solution = solve(problem, options=options)
    return solution, time.perf_counter() - started


def test_the_payload_case_reaches_the_independent_optimum(payload_solution):
    solution, _ = payload_solution
    assert solution.success, solution.message
    assert solution.cost["total"] == pytest.approx(PAYLOAD_OPTIMUM, rel=1e-4)
    assert solution.second_order.checked and solution.second_order.minimum
    # the naive first step (R = 1 -> 0.1) lands on the saddle branch and is refused
    refused = [step for step in solution.stats.steps if step["refused"]]
    assert refused and "the state cost rose" in refused[0]["refused"]
    assert refused[0]["R_scale"] == pytest.approx(1e5)


def test_the_first_step_unguarded_lands_on_a_branch_that_is_not_a_minimum():
    """From R = 1 to R = 0.1 in one step: without the guard the step converges onto a saddle
    (Jacobi's condition fails there); the guarded continuation reaches R = 0.1 on a minimum
    whose state cost is lower."""
    planning = build(payload_problem())
    ocp = planning.ocp
    options = SolveOptions.from_problem(payload_problem())
    t, y = planning.first_guess(options)
    R = float(ocp.R.max())
    start, target = 1.0 / R, 0.1 / R

    def run(guard):
        settings = ContinuationSettings(tol=1e-4, max_nodes=20000)
        return continuation(planning.bvp, start, target, t, y, settings, accept_step=guard)

    unguarded = run(None)
    guarded = run(MinimumBranchGuard(ocp, target=target))
    assert unguarded.success and guarded.success
    assert len(unguarded.steps) == 3  # the start, its scaled re-solve, one step of x10
    assert state_cost(ocp, unguarded.solution) > 1.1 * state_cost(ocp, guarded.solution)
    saddle = second_order_check(ocp, unguarded.solution, target)
    minimum = second_order_check(ocp, guarded.solution, target)
    assert saddle.checked and not saddle.minimum
    assert minimum.checked and minimum.minimum


def test_the_guard_leaves_the_paper_problems_alone(paper_deflection, paper_joint_velocity):
    for solution in (paper_deflection, paper_joint_velocity):
        assert not any(step["refused"] for step in solution.stats.steps)
        assert [e["chosen"] for e in solution.summary()["extremals"]] == [True]
        assert solution.summary()["extremals"][0]["second_order"] == "local minimum"
    assert paper_deflection.metrics["J_deflection"] == pytest.approx(1.43871e-3, rel=1e-5)
    assert paper_joint_velocity.metrics["J_joint_velocity"] == pytest.approx(0.0959191, rel=1e-6)


class _Interpolant:
    """A BVP solution whose states are given functions of t (for the guard alone)."""

    def __init__(self, states, N):
        self.states, self.N = states, N
        self.t = np.linspace(0.0, 2.0, 11)

    def sol(self, t):
        t = np.atleast_1d(t)
        y = np.zeros((2 * self.N, t.size))
        y[: self.N] = self.states(t)
        return y


def test_the_guard_refuses_a_state_cost_that_rises_as_R_falls():
    ocp = build(load_example("paper-deflection")).ocp
    N = ocp.layout.N
    phi = ocp.layout.state_blocks["phi"]

    def deflected(amplitude):
        def states(t):
            x = np.zeros((N, t.size))
            x[phi] = amplitude * np.sin(t)
            return x

        return _Interpolant(states, N)

    small, large = deflected(0.01), deflected(0.02)
    # the state cost is J1 = int Phi^T Phi dt here: 2 (a^2) int_0^2 sin^2 t dt
    assert state_cost(ocp, small) == pytest.approx(2 * 1e-4 * (1 - np.sin(4) / 4), rel=1e-9)
    guard = MinimumBranchGuard(ocp, jacobi=False)
    falling = StepCandidate(0.1, 10.0, None, large, 1.0, small)  # R fell, the cost rose 4x
    assert "the state cost rose" in guard(falling)
    assert guard(StepCandidate(0.1, 10.0, None, small, 1.0, large)) is True
    assert guard(StepCandidate(10.0, 10.0, None, large, 1.0, small)) is True  # R rose
    assert guard.refusals == 1


def test_a_time_limit_ends_the_search_with_the_best_so_far():
    problem = load_example("paper-deflection")
    # far below the search's own time on any machine (at 0.3 s a fast one finished the whole
    # search inside the limit, and the test failed)
    options = SolveOptions.from_problem(problem).replace(time_limit=0.02)
    started = time.perf_counter()
    solution = solve(problem, options=options)
    assert time.perf_counter() - started < 60
    assert not solution.success
    assert "time limit" in solution.message
    assert any("time limit" in warning for warning in solution.warnings)


SOFT_OPTIMUM = 7.5675e-3  # the independent direct transcription's (module docstring)


def soft_link_problem():
    paper = load_example("paper-deflection")
    links = list(paper.robot.links)
    links[1] = dataclasses.replace(links[1], youngs_modulus=0.3 * links[1].youngs_modulus)
    return dataclasses.replace(
        paper, name="soft-link", robot=dataclasses.replace(paper.robot, links=tuple(links))
    )


def test_direct_starts_find_the_soft_links_minimum_that_continuation_misses():
    """Link 2 at 0.3 E: continuation in R stalls near R = 1.8e-6 (on a dearer branch); a direct
    start refined at R = 1e-6 converges to the independent optimum, a local minimum. The default
    search (continuation, then direct starts) reaches it too, after the stall: about a minute,
    measured in benchmarks/."""
    problem = soft_link_problem()
    options = SolveOptions.from_problem(problem).replace(starts=("direct",))
    solution = solve(problem, options=options)
    assert solution.success, solution.message
    assert solution.cost["total"] <= SOFT_OPTIMUM * (1 + 1e-4)
    assert solution.cost["total"] == pytest.approx(SOFT_OPTIMUM, rel=1e-4)
    assert solution.second_order.checked and solution.second_order.minimum
    chosen = [e for e in solution.extremals if e["chosen"]]
    assert len(chosen) == 1 and chosen[0]["how"].startswith("direct start")
    # every extremal listed is distinct, and the returned one is the cheapest local minimum
    minima = [e for e in solution.extremals if e["second_order"] == "local minimum"]
    assert chosen[0]["cost"] == min(e["cost"] for e in minima)


def test_a_start_that_leads_the_plain_continuation_to_a_saddle_still_ends_on_the_minimum():
    """Started at R = 1e-2, the plain continuation of problem 1 ends on an extremal with
    J1 = 0.58 that has a conjugate point (tests/test_conjugate_points.py); the search refuses
    that branch or finds the minimum by another path, and returns the paper's J1."""
    problem = load_example("paper-deflection")
    options = SolveOptions.from_problem(problem).replace(start_control_weight=1e-2)
    solution = solve(problem, options=options)
    assert solution.success and solution.second_order.minimum
    assert solution.metrics["J_deflection"] == pytest.approx(1.43871e-3, rel=1e-5)


# CasADi direct transcription of the payload case at R = 1e-4 (benchmarks/variations.py
# --only payload-R1e-4: Hermite-Simpson, IPOPT, from a naive start; N = 400 and 800 give
# 0.025265271 and 0.025265275). The saddle branch's cost there, 2.17, is the one the
# robust-solving issue measured on the unguarded continuation.
PAYLOAD_OPTIMUM_R1e_4 = 0.0252653
PAYLOAD_SADDLE_R1e_4 = 2.17


def payload_problem_at(R: float):
    from flexbvp import parse_problem

    document = payload_problem().to_dict()
    document["objective"]["R"] = R
    return parse_problem(document, source="payload at R")


def test_the_load_fields_are_the_payload_and_gravity_that_are_not_zero():
    from flexbvp.search.automatic import load_fields

    assert load_fields(load_example("paper-deflection")) == []
    assert load_fields(payload_problem()) == [
        ("robot.payload.mass", 0.0),
        ("robot.payload.inertia", 0.0),
    ]
    document = load_example("paper-deflection").to_dict()
    document["robot"]["gravity"] = 9.81
    from flexbvp import parse_problem

    assert load_fields(parse_problem(document, source="gravity")) == [("robot.gravity", 0.0)]


def test_when_continuation_ends_on_a_saddle_the_homotopy_from_the_unloaded_arm_finds_the_minimum():
    """Unguarded steps of x10 in R put the payload case on its saddle branch (a converged
    extremal that is not a minimum). The search then continues from the arm without payload,
    which the same steps solve, in the payload at the asked R, and returns that minimum; both
    extremals are listed."""
    problem = payload_problem_at(1e-4)
    options = SolveOptions.from_problem(problem).replace(
        guard=False,
        starts=("continuation", "homotopy"),
        continuation=(1e4, 1e3, 1e2, 1e1, 1.0),
    )
    lines: list[str] = []
    solution = solve(problem, options=options, progress=lines.append)
    assert solution.success, solution.message
    assert solution.second_order.checked and solution.second_order.minimum
    assert solution.cost["total"] == pytest.approx(PAYLOAD_OPTIMUM_R1e_4, rel=1e-5)
    saddle, minimum = solution.extremals
    assert saddle["second_order"] == "not a minimum" and not saddle["chosen"]
    assert saddle["cost"] == pytest.approx(PAYLOAD_SADDLE_R1e_4, rel=1e-2)
    assert minimum["chosen"] and minimum["second_order"] == "local minimum"
    assert minimum["how"].startswith("homotopy from the unloaded arm")
    assert any("trying the homotopy from the unloaded arm" in line for line in lines)
    assert any("the homotopy from the unloaded arm" in w for w in solution.warnings)


def test_the_homotopy_path_is_not_tried_when_not_allowed_or_when_a_minimum_was_found():
    from flexbvp.search import automatic

    problem = payload_problem_at(1e-4)
    options = SolveOptions.from_problem(problem).replace(starts=("continuation",))

    class Answer:  # what the fallback looks at: success and the second-order verdict
        success = False
        second_order = None

    assert not automatic.wanted(Answer(), options, problem)
    assert not automatic.wanted(
        Answer(), options.replace(starts="auto"), load_example("paper-deflection")
    )
    assert automatic.wanted(Answer(), options.replace(starts="auto"), problem)


# Problem 1 with t_final = 3 s has two local minima. No problem of this class has minima known
# in closed form (a rigid arm's reduced dynamics is theta_r'' = u with quadratic costs, a
# convex problem; non-convexity comes only with the flexible dynamics or the inverse
# kinematics), so both are referenced by the CasADi direct method (benchmarks/direct_casadi.py,
# Hermite-Simpson, IPOPT) started from each of flexbvp's two extremals and converging back to
# it, Richardson over N = 400 and 800: 0.0020563606 (found by the R-continuation) and
# 0.0019143508 (a direct start at rest, refined), each within 6e-10 of flexbvp's.
TF3_CONTINUATION_MINIMUM = 0.0020563606
TF3_BETTER_MINIMUM = 0.0019143508


def test_of_two_local_minima_the_cheaper_is_returned_and_both_are_listed():
    document = load_example("paper-deflection").to_dict()
    document["task"]["t_final"] = 3.0
    from flexbvp import parse_problem

    problem = parse_problem(document, source="p1 at tf = 3 s")
    solution = solve(problem)
    assert solution.success and solution.second_order.minimum
    assert solution.cost["total"] == pytest.approx(TF3_BETTER_MINIMUM, rel=1e-6)
    minima = sorted(e["cost"] for e in solution.extremals if e["second_order"] == "local minimum")
    assert len(minima) == 2
    assert minima == pytest.approx([TF3_BETTER_MINIMUM, TF3_CONTINUATION_MINIMUM], rel=1e-6)
    chosen = [e for e in solution.extremals if e["chosen"]]
    assert len(chosen) == 1 and chosen[0]["cost"] == min(minima)
    # the default path (R-continuation) found the dearer one: the user is told
    assert any("cheaper" in w for w in solution.warnings), solution.warnings


def test_at_a_loose_tol_the_paper_joint_velocity_optimum_is_still_a_minimum():
    """Problem 2 at tol 1e-3 (126 nodes): Jacobi's condition swept on that mesh finds a conjugate
    point at 1.64 s, on 500 or more uniform nodes none; the search sweeps the mesh predicted for
    1e-6 (SearchPolicy.sweep_tol) and returns the paper's minimum (J2 = 0.0959191,
    module docstring) as a local minimum, as at tol 1e-6."""
    problem = load_example("paper-joint-velocity")
    options = SolveOptions.from_problem(problem).replace(tol=1e-3)
    solution = solve(problem, options=options)
    assert solution.success, solution.message
    assert solution.second_order.checked and solution.second_order.minimum
    assert solution.metrics["J_joint_velocity"] == pytest.approx(0.0959191, rel=1e-3)


def test_when_both_direct_starts_end_on_one_minimum_the_continuation_is_not_run():
    """Problem 1: the starts from the coasting motion and from rest reach one minimum (the
    paper's, J1 = 1.43871e-3), so ``starts: auto`` leaves the R-continuation out; listed, it
    runs, from R = 1 (within its work bound, which stops it before the target here), and the
    answer is the same minimum."""
    problem = load_example("paper-deflection")
    planning = build(problem)
    runs = {}
    for starts in ("auto", ("direct", "continuation")):
        lines = []
        options = SolveOptions.from_problem(problem).replace(starts=starts)
        solution = solve(problem, options=options, planning=planning, progress=lines.append)
        assert solution.success and solution.second_order.minimum
        assert solution.metrics["J_deflection"] == pytest.approx(1.43871e-3, rel=1e-5)
        assert len(solution.extremals) == 1
        continued = any("continuation step 1: R = 1 (start)" in line for line in lines)
        runs[starts if isinstance(starts, str) else "listed"] = (continued, lines)
    continued, lines = runs["auto"]
    assert not continued
    assert any("direct starts all ended on the minimum" in line for line in lines), lines
    assert runs["listed"][0]


def test_an_extremal_solved_to_the_loose_tolerance_only_says_so():
    """Problem 1 with link 2 three times softer: the start from rest ends on a dearer extremal
    (0.007659 against 0.0075675; the cheaper one is the direct method's minimum in
    benchmarks/results/variations.md), solved to the loose tolerance only. Its label says it was
    refined to that tolerance only, and its verdict, that it was made at that tolerance."""
    document = load_example("paper-deflection").to_dict()
    link = document["robot"]["links"][1]
    link["youngs_modulus"] = 0.3 * float(link["youngs_modulus"])
    solution = solve(parse_problem(document, source="softer link 2"))
    assert solution.cost["total"] == pytest.approx(0.007567513, rel=1e-6)
    dearer = [e for e in solution.extremals if not e["chosen"]]
    assert len(dearer) == 1
    assert dearer[0]["how"] == (
        "direct start (rest) refined at the requested R, to tol 0.001 only: dearer than a "
        "known minimum"
    )
    assert dearer[0]["second_order"].endswith(" at tol 0.001, not refined")

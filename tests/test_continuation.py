"""flexbvp.solvers.continuation, .mesh and .initial_guess."""

import dataclasses
import math
import re

import numpy as np
import pytest
from bvp_cases import boundary_layer, linear_quadratic
from numpy.testing import assert_allclose
from test_collocation import _tiny_block, assert_matches, check_grid, corner_layer

from flexbvp.exceptions import IntegrationError, SingularReductionError
from flexbvp.solvers import BVP, BVPSolution
from flexbvp.solvers.collocation import solve
from flexbvp.solvers.continuation import (
    GROWTH_POWER,
    INITIAL_FACTOR,
    INTERMEDIATE_TOL,
    MAX_FACTOR,
    NODE_BUDGET_FLOOR,
    NODE_BUDGET_GROWTH,
    ContinuationResult,
    ContinuationSettings,
    StepPolicy,
    auto_scale,
    continuation,
)
from flexbvp.solvers.continuation_driver import LAST_CHANCE_MIN_NODES
from flexbvp.solvers.continuation_records import OWN_MESH_MOST
from flexbvp.solvers.initial_guess import forward_guess
from flexbvp.solvers.mesh import coarsen

TOL = 1e-6

_POLICY_FIELDS = ("max_steps", "min_factor", "intermediate_tol")
_SETTINGS_FIELDS = {f.name for f in dataclasses.fields(ContinuationSettings)}


def _continue(family, start, target, t, y, *, progress=None, events=None, policy=None, **options):
    """:func:`continuation` with its settings given as keywords: the step policy's fields, the
    settings' fields, ``progress(line)`` fed each step event's text, and every other keyword a
    method option."""
    accept_step = options.pop("accept_step", None)
    changes = {key: options.pop(key) for key in _POLICY_FIELDS if key in options}
    policy = StepPolicy() if policy is None else policy
    if changes and isinstance(policy, StepPolicy):
        policy = dataclasses.replace(policy, **changes)
    fields = {key: options.pop(key) for key in list(options) if key in _SETTINGS_FIELDS}
    settings = ContinuationSettings(policy=policy, method_options=options, **fields)
    if progress is not None:
        events = lambda event: progress(event.text)  # noqa: E731
    return continuation(
        family, start, target, t, y, settings, events=events, accept_step=accept_step
    )


def layer_family(p):
    return boundary_layer(p).bvp


# --- continuation on real problems ------------------------------------------------------------


def test_boundary_layer_down_to_1e_6_matches_closed_form():
    start = boundary_layer(1e-1)
    res = _continue(layer_family, 1e-1, 1e-6, start.t_guess, start.y_guess, tol=TOL)
    assert isinstance(res, ContinuationResult)
    assert res.success, res.message
    assert res.parameter == 1e-6
    assert res.steps[-1].p == 1e-6 and res.steps[-1].success
    assert res.message == f"reached the target p = 1e-06 in {len(res.steps)} solves (0 failed)"
    converged = [s.p for s in res.steps if s.success]
    assert all(b < a for a, b in zip(converged, converged[1:], strict=False))
    assert res.total_time_s >= sum(s.time_s for s in res.steps)
    # every solve before the target only supplies a guess, solved to the looser tolerance; the
    # target is solved to tol from that guess, and the closed form holds to tol all the same
    assert [s.tol for s in res.steps] == [INTERMEDIATE_TOL] * (len(res.steps) - 1) + [TOL]
    t = check_grid(0.0, 1.0, layer_at=0.0)
    assert_matches(boundary_layer(1e-6).exact, res.solution.sol, t, TOL)
    # collocation returns an interpolant, so from the third solve on (two converged solutions,
    # the start included) the guess is the secant prediction
    assert [s.predicted for s in res.steps] == [False, False] + [True] * (len(res.steps) - 2)


def test_corner_layer_fails_directly_and_converges_by_continuation():
    # The nonlinear corner layer at eps = 1e-3: from the straight line Newton diverges (see
    # test_collocation); from eps = 1e-1 the continuation reaches it.
    _, _, t, y = corner_layer(1e-1)
    _, _, t_direct, y_direct = corner_layer(1e-3)
    family = lambda p: corner_layer(p)[0]  # noqa: E731

    direct = _continue(family, 1e-1, 1e-3, t_direct, y_direct, schedule="off")
    assert not direct.success
    assert direct.parameter is None
    assert direct.message.startswith(
        "the solve at the start value p = 0.001 failed: A singular Jacobian encountered"
    )

    res = _continue(family, 1e-1, 1e-3, t, y, tol=TOL)
    assert res.success, res.message
    assert_matches(corner_layer(1e-3)[1], res.solution.sol, check_grid(0, 1, 0.745), TOL)


@pytest.mark.parametrize("intermediate_tol", [TOL, None], ids=["all-at-tol", "default"])
def test_remeshing_stops_the_node_count_ratchet(intermediate_tol):
    # 21 steps, as in a measured case of the arm. Without re-meshing every node any step
    # inserted stays; re-meshed, the count follows what each eps needs.
    start = boundary_layer(1e-1)
    schedule = list(np.geomspace(1e-1, 1e-6, 22)[1:-1])
    nodes, niter = {}, {}
    for remesh in (True, False):
        res = _continue(
            layer_family,
            1e-1,
            1e-6,
            start.t_guess,
            start.y_guess,
            schedule=schedule,
            remesh=remesh,
            intermediate_tol=intermediate_tol,
        )
        assert res.success, res.message
        assert len(res.steps) == 22
        t = check_grid(0.0, 1.0, layer_at=0.0)
        assert_matches(boundary_layer(1e-6).exact, res.solution.sol, t, TOL)
        nodes[remesh] = [s.nodes for s in res.steps]
        niter[remesh] = [s.niter for s in res.steps]
    # the ratchet itself: solve_bvp only inserts nodes
    assert all(b >= a for a, b in zip(nodes[False], nodes[False][1:], strict=False))
    direct = solve(layer_family(1e-6), start.t_guess, start.y_guess, tol=TOL)
    if intermediate_tol == TOL:
        # Every step at tol (the behaviour before intermediate_tol): measured 1162 nodes at the
        # end without re-meshing, 584 re-meshed; a direct solve at 1e-6 from the plain guess
        # takes 602.
        assert nodes[True][-1] < 0.6 * nodes[False][-1]
    else:
        # The 21 solves before the target are solved to INTERMEDIATE_TOL, where eps needs far
        # fewer nodes, so the ratchet is there at a smaller scale (measured 113 nodes at the last
        # of them without re-meshing, 70 re-meshed). The target's step tightens the tolerance a
        # thousandfold: re-meshed, it starts on the mesh the residual model predicts for tol
        # (flexbvp.solvers.mesh, "Refining"), and converges in 2 iterations on 485 nodes;
        # without, solve_bvp refines the loose mesh in 4 iterations to 547 nodes.
        assert nodes[True][-2] < 0.7 * nodes[False][-2]
        assert niter[True][-1] <= 2 < niter[False][-1]
        assert nodes[True][-1] < nodes[False][-1]
    assert nodes[True][-1] <= 1.1 * direct.nodes


def test_auto_scale_makes_tiny_components_accurate():
    # _tiny_block(eps): an O(1) linear-quadratic block and 1e-7 x boundary_layer(eps).
    _, _, t, y, _ = _tiny_block(1e-2)
    family = lambda p: _tiny_block(p)[0]  # noqa: E731
    tt = check_grid(0.0, 1.0, layer_at=0.0)
    target_exact = _tiny_block(1e-4)[1](tt)
    peak = np.max(np.abs(target_exact), axis=1)
    errors = {}
    for scale in ("auto", None):
        solutions = []

        def method(bvp, t, y, solutions=solutions, **options):
            solutions.append(solve(bvp, t, y, **options))
            return solutions[-1]

        res = _continue(family, 1e-2, 1e-4, t, y, scale=scale, tol=TOL, method=method)
        assert res.success, res.message
        errors[scale] = np.max(np.abs(res.solution.sol(tt) - target_exact), axis=1) / peak
        if scale == "auto":
            # the unscaled start is solved again with its auto scale (1e-7 components)
            assert [s.p for s in res.steps[:2]] == [1e-2, 1e-2]
            # the last step's scale is the auto scale of the previous converged solution ...
            used = res.solution.extra["scale"]
            before, eps_before = solutions[-2], res.steps[-2].p
            assert before.success and 1e-4 < eps_before < 1e-2
            assert_allclose(used, auto_scale(before.y), rtol=1e-15)
            # ... which is its peak over its nodes, capped at 1: the first five components do
            # not depend on eps, the last peaks at t = 0 at 1e-7 / sqrt(eps_before). Compared
            # with the exact solution over the same nodes: the previous solution is solved to
            # INTERMEDIATE_TOL on few nodes (measured 27), and its peak over them falls short of
            # the true one (1.4e-3 in component 1), not of the exact solution's over them.
            exact_before = _tiny_block(eps_before)[1](before.t)
            assert_allclose(used, np.minimum(np.max(np.abs(exact_before), axis=1), 1.0), rtol=1e-3)
            assert_allclose(used[5], 1e-7 / math.sqrt(eps_before), rtol=1e-3)
    assert np.all(errors["auto"] <= TOL)
    # measured: 2.4e-4 unscaled (48 nodes at the end), 9.7e-9 auto-scaled (307 nodes)
    assert np.all(errors[None][4:] > 50 * TOL)


def test_auto_scale_rule():
    y = np.array([[1.0, -3.0], [1e-7, -2e-7], [0.0, 0.0], [0.5, 0.1]])
    # cap 1; the tiny row keeps its peak; the zero row gets 1e-8 x the largest peak (3)
    assert_allclose(auto_scale(y), [1.0, 2e-7, 3e-8, 0.5])
    assert_allclose(auto_scale(np.zeros((2, 3))), [1.0, 1.0])
    assert_allclose(auto_scale(np.array([[1e-20], [0.0]])), [1e-12, 1e-12])


# --- the step rule, with a fake method ---------------------------------------------------------


class Tag:
    """A right-hand side that carries its parameter, for the fake method to read.

    ``rhs(t, y, p)``, when given, is what it returns (else zeros): the driver calls ``fun`` to
    re-mesh and to check the secant prediction.
    """

    def __init__(self, p, rhs=None):
        self.p = p
        self.rhs = rhs

    def __call__(self, t, y):
        return np.zeros_like(y) if self.rhs is None else self.rhs(t, y, self.p)


def fake_family(p):
    return BVP(fun=Tag(p), bc=lambda ya, yb: ya, a=0.0, b=1.0, n=1)


NODES_EXCEEDED = "The maximum number of mesh nodes is exceeded."


class FakeMethod:
    """Converges iff the step from its last success is at most ``max_factor``, p >= ``wall`` and,
    for p < ``needs_below``, it is given at least ``needs_nodes`` nodes; records every call.

    Without ``exact`` it returns the guess with ``sol=None``, as a method with no interpolant
    does. With ``exact(t, p) -> (n, m)`` a success returns that solution, and it as ``sol``.
    """

    def __init__(
        self, max_factor=math.inf, wall=0.0, niter=1, needs_nodes=0, needs_below=1.0, exact=None
    ):
        self.max_factor, self.wall, self.niter = max_factor, wall, niter
        self.needs_nodes, self.needs_below, self.exact = needs_nodes, needs_below, exact
        self.last = None
        self.calls, self.tols, self.budgets, self.guesses = [], [], [], []

    def __call__(self, bvp, t, y, *, tol, max_nodes):
        p = bvp.fun.p
        factor = 1.0 if self.last is None else max(p / self.last, self.last / p)
        near = factor <= self.max_factor * (1 + 1e-12) and p >= self.wall
        ok = near and (p >= self.needs_below or max_nodes >= self.needs_nodes)
        self.calls.append(p)
        self.tols.append(tol)
        self.budgets.append(max_nodes)
        self.guesses.append((np.array(t), np.array(y)))
        sol = None
        if ok:
            self.last = p
            if self.exact is not None:
                y = self.exact(t, p)
                sol = lambda s: self.exact(np.asarray(s), p)  # noqa: E731
        return BVPSolution(
            success=ok,
            status=0 if ok else 1,
            message="ok" if ok else ("too far" if not near else NODES_EXCEEDED),
            t=t,
            y=y,
            sol=sol,
            method="fake",
            niter=self.niter,
            nodes=t.size,
        )


T0 = np.linspace(0.0, 1.0, 11)
Y0 = np.ones((1, 11))


def run_fake(method, start=1.0, target=1e-6, **options):
    return _continue(fake_family, start, target, T0, Y0, method=method, **options)


def test_failure_shrinks_and_easy_success_grows():
    method = FakeMethod(max_factor=4.0)
    res = run_fake(method)
    assert res.success, res.message
    steps = res.steps
    assert [s.p for s in steps] == method.calls
    assert steps[0].p == 1.0 and steps[-1].p == 1e-6 == res.parameter
    assert all(1e-6 <= s.p <= 1.0 for s in steps)  # never past the target
    assert steps[1].factor == pytest.approx(INITIAL_FACTOR)
    shrunk = grown = held = 0
    recovering = False
    for prev, step in zip(steps[1:], steps[2:], strict=False):
        assert prev.success == (prev.factor <= 4.0 * (1 + 1e-12))
        if step is steps[-1]:
            break  # the last step may be cut to land on the target
        if prev.success and not recovering:
            expected = min(prev.factor**GROWTH_POWER, MAX_FACTOR)
            grown += 1
        elif prev.success:
            # the first success after a failure keeps its factor (HOLD_AFTER_FAILURE)
            expected = prev.factor
            held += 1
        else:
            expected = math.sqrt(prev.factor)
            shrunk += 1
        recovering = not prev.success
        assert step.factor == pytest.approx(expected, rel=1e-12)
    assert shrunk >= 3 and grown >= 3 and held >= 1
    # no interpolant (sol=None): every step starts from the plain warm start
    assert not any(s.predicted for s in steps)
    for t, y in method.guesses:
        assert_allclose(y, np.ones((1, t.size)))


def test_hard_success_keeps_the_factor():
    method = FakeMethod(max_factor=4.0, niter=5)  # converges, but not easily
    res = run_fake(method, target=1e-3)
    assert res.success
    factors = [s.factor for s in res.steps[1:]]
    # 10 fails, sqrt(10) = 3.16 succeeds and is then kept for every step but the cut last one
    assert factors[0] == pytest.approx(10.0)
    assert all(f == pytest.approx(math.sqrt(10.0)) for f in factors[1:-1])
    assert factors[-1] <= math.sqrt(10.0) * (1 + 1e-9)  # it may be cut to land on the target


def test_stall_message_says_where():
    res = run_fake(FakeMethod(wall=3.2e-5))
    assert not res.success
    # the last failed factor is below min_factor**2 (its square root is below min_factor)
    assert 3.2e-5 <= res.parameter < 3.2e-5 * 1.02**2
    assert res.solution.success  # the last converged solution
    assert re.fullmatch(
        r"continuation stalled at p = 3\.2\de-05 \(target 1e-06\): the step to p = 3\.1\de-05 "
        r"failed \(too far\) and the next factor 1\.0\d+ would be below min_factor = 1\.02",
        res.message,
    ), res.message


def test_start_failure_is_reported():
    res = run_fake(FakeMethod(wall=2.0))
    assert not res.success
    assert res.parameter is None
    assert not res.solution.success
    assert len(res.steps) == 1
    assert res.message == (
        "the solve at the start value p = 1 failed: too far; start from a better-conditioned "
        "value or a better guess"
    )


def test_max_steps():
    res = run_fake(FakeMethod(max_factor=1.5), max_steps=5)
    assert not res.success
    assert len(res.steps) == 5
    # factors 10, 10^(1/2), 10^(1/4) fail; 10^(1/8) = 1.33 converges at p = 0.75, the last
    # accepted value, which the message names and the result returns
    assert res.parameter == pytest.approx(10**-0.125, rel=1e-11) and res.solution.success
    assert (
        res.message == "continuation stopped after max_steps = 5 solves at p = 0.75 (target 1e-06)"
    )


def test_listed_schedule_is_followed_and_subdivided():
    method = FakeMethod(max_factor=4.0)
    res = run_fake(method, schedule=[1.0, 0.5, 0.2, 1e-3])
    assert res.success, res.message
    converged = [s.p for s in res.steps if s.success]
    order = [converged.index(v) for v in (0.5, 0.2, 1e-3, 1e-6)]
    assert order == sorted(order)
    # 1 -> 0.5 and 0.5 -> 0.2 are tried directly; 0.2 -> 1e-3 (factor 200) is subdivided.
    assert [s.p for s in res.steps[:4]] == [1.0, 0.5, 0.2, 1e-3]
    assert not res.steps[3].success
    assert res.steps[4].factor == pytest.approx(math.sqrt(200.0))


def test_schedule_off_solves_at_target_only():
    method = FakeMethod()
    res = run_fake(method, schedule="off")
    assert res.success
    assert method.calls == [1e-6]


def test_increasing_parameter():
    method = FakeMethod(max_factor=4.0)
    res = run_fake(method, start=1e-3, target=2.0)
    assert res.success
    assert res.steps[-1].p == 2.0
    assert all(1e-3 <= p <= 2.0 for p in method.calls)


def test_progress_once_per_step():
    lines = []
    res = run_fake(FakeMethod(max_factor=4.0), target=1e-2, progress=lines.append)
    assert len(lines) == len(res.steps)
    assert (
        lines[0]
        == "continuation step 1: p = 1 (start) converged, 11 nodes, 1 iterations, "
        + (lines[0].rsplit(", ", 1)[1])
    )
    pattern = (
        r"continuation step \d+: p = \S+ \(factor \S+\) (converged|failed \(too far\)), "
        r"11 nodes, 1 iterations, \d+\.\d\d s"
    )
    assert all(re.fullmatch(pattern, line) for line in lines[1:]), lines


def without_time(line):
    return line.rsplit(", ", 1)[0]


def test_progress_names_the_parameter_in_the_callers_units():
    # a continuation in p = R / R_max from p = 1e6 (R = 1) to p = 1 (R = R_max = 1e-6)
    lines = []
    res = run_fake(
        FakeMethod(max_factor=4.0),
        start=1e6,
        target=1.0,
        progress=lines.append,
        name="R",
        display_scale=1e-6,
    )
    assert res.success
    assert (
        without_time(lines[0])
        == "continuation step 1: R = 1 (start) converged, 11 nodes, 1 iterations"
    )
    # the first step tries a factor 10 and fails (the fake converges up to 4), then sqrt(10)
    assert without_time(lines[1]) == (
        "continuation step 2: R = 0.1 (factor 10) failed (too far), 11 nodes, 1 iterations"
    )
    assert without_time(lines[2]).startswith(
        "continuation step 3: R = 0.3162 (factor 3.16) converged"
    )
    assert all(" p = " not in line for line in lines)
    failed = sum(not s.success for s in res.steps)
    assert (
        res.message == f"reached the target R = 1e-06 in {len(res.steps)} solves ({failed} failed)"
    )
    # the records keep the parameter itself
    assert res.steps[0].p == 1e6 and res.steps[-1].p == 1.0 == res.parameter
    stalled = run_fake(FakeMethod(wall=3.2e1), start=1e6, target=1.0, name="R", display_scale=1e-6)
    assert re.fullmatch(
        r"continuation stalled at R = 3\.2\de-05 \(target 1e-06\): the step to R = 3\.1\de-05 "
        r"failed \(too far\) and the next factor 1\.0\d+ would be below min_factor = 1\.02",
        stalled.message,
    ), stalled.message


def test_the_rescaled_start_is_not_shown_as_the_start_again():
    # a first guess of magnitude 1e-3: its auto scale is below RESCALE_START_BELOW, so the start
    # is solved twice, unscaled and then scaled
    lines = []
    res = _continue(
        fake_family, 1.0, 1e-2, T0, 1e-3 * Y0, method=FakeMethod(), progress=lines.append
    )
    assert res.success
    assert [(s.p, s.factor) for s in res.steps[:2]] == [(1.0, 1.0), (1.0, 1.0)]
    assert [without_time(line) for line in lines[:2]] == [
        "continuation step 1: p = 1 (start) converged, 11 nodes, 1 iterations",
        "continuation step 2: p = 1 (start again, auto-scaled, smallest scale 0.001) converged, "
        "11 nodes, 1 iterations",
    ]
    assert len(set(map(without_time, lines))) == len(lines)


def test_progress_says_when_a_step_ran_out_of_its_own_node_budget():
    # every p below 1 needs 3000 nodes; a step from 11 nodes gets NODE_BUDGET_FLOOR of 100000
    lines = []
    res = run_fake(FakeMethod(needs_nodes=3000), target=0.5, progress=lines.append)
    assert res.success
    out_of_budget = [line for line, s in zip(lines, res.steps, strict=True) if not s.success]
    assert len(out_of_budget) >= 2
    for line in out_of_budget:
        assert f"failed (this step's node budget ({NODE_BUDGET_FLOOR}) exceeded)" in line
        assert NODES_EXCEEDED not in line
    # the record keeps the method's message
    assert all(s.message == NODES_EXCEEDED for s in res.steps if not s.success)
    # when the budget is all of max_nodes the method's message is the right one
    lines = []
    res = run_fake(
        FakeMethod(needs_nodes=3000),
        target=0.99,
        max_nodes=NODE_BUDGET_FLOOR,
        progress=lines.append,
    )
    assert not res.success
    assert f"failed ({NODES_EXCEEDED})" in lines[-1]
    assert "node budget" not in lines[-1] and "node budget" not in res.message


# --- the guard: accept_step ----------------------------------------------------------------------


def test_a_refused_step_is_retried_with_a_smaller_factor():
    seen = []

    def guard(candidate):
        seen.append(candidate)
        return True if candidate.factor <= 4.0 else f"a factor {candidate.factor:.3g} is too far"

    lines = []
    method = FakeMethod()  # converges on any step: only the guard stops a step
    res = run_fake(method, target=1e-2, accept_step=guard, progress=lines.append)
    assert res.success, res.message
    first, refused, retried = res.steps[:3]
    assert (first.p, first.success) == (1.0, True)
    # the method converged at 0.1 (factor 10), the guard refused it ...
    assert (refused.p, refused.factor, refused.success) == (0.1, pytest.approx(10.0), False)
    assert refused.refused == "a factor 10 is too far"
    assert refused.message == "ok"
    assert "converged but refused (a factor 10 is too far)" in lines[1]
    # ... and the step is retried from p = 1 with the square root of the factor
    assert retried.factor == pytest.approx(math.sqrt(10.0)) and retried.success
    assert retried.p == pytest.approx(1.0 / math.sqrt(10.0), rel=1e-11)
    # the guard was shown each converged step after the start, with where it started from
    assert [c.p for c in seen] == [s.p for s in res.steps[1:]]
    assert seen[0].previous_p == 1.0 and seen[0].previous.success
    assert seen[1].previous_p == 1.0  # the refused step left the last accepted one as it was
    assert seen[2].previous_p == retried.p
    assert all(c.solution.success and c.bvp.fun.p == c.p for c in seen)
    # a refusal is a failure like any other: the factor after it is held, not grown at once
    assert res.steps[3].factor == pytest.approx(math.sqrt(10.0))
    # 1 -> 0.1 refused, 0.316 (held), 0.1 (grown to 5.62), 0.0178 refused, 0.0422 (held), 0.0178
    # (grown), 0.01
    assert res.message == "reached the target p = 0.01 in 8 solves (2 failed)"


def test_a_guard_that_refuses_everything_stalls_without_a_last_chance():
    method = FakeMethod()
    res = run_fake(method, target=0.5, accept_step=lambda candidate: False)
    assert not res.success
    assert res.parameter == 1.0 and res.solution.success
    assert all(s.refused == "refused by accept_step" for s in res.steps[1:])
    # refused steps are not retried with the whole max_nodes: more nodes do not change a verdict
    assert method.budgets == [100000] + [NODE_BUDGET_FLOOR] * (len(res.steps) - 1)
    # factors 2, 2^(1/2), ..., 2^(1/32) = 1.022 (p = 0.979) are refused; 2^(1/64) is below 1.02
    assert len(res.steps) == 7
    assert res.message == (
        "continuation stalled at p = 1 (target 0.5): the step to p = 0.979 was refused (refused by "
        "accept_step) and the next factor 1.011 would be below min_factor = 1.02"
    )


def test_a_guard_must_say_true_false_or_why():
    with pytest.raises(TypeError, match=r"^accept_step must return True, False or a reason"):
        run_fake(FakeMethod(), accept_step=lambda candidate: None)
    with pytest.raises(ValueError, match=r"^`accept_step` must be callable or None\.$"):
        run_fake(FakeMethod(), accept_step="yes")


def test_policy_and_its_shorthands():
    method = FakeMethod()
    res = run_fake(method, target=0.01, policy=StepPolicy(initial_factor=2.0, growth_power=1.0))
    assert res.success
    assert [s.factor for s in res.steps[1:-1]] == pytest.approx([2.0] * (len(res.steps) - 2))
    # a shorthand overrides the policy's field
    res = run_fake(FakeMethod(wall=0.5), policy=StepPolicy(min_factor=1.5), min_factor=1.02)
    assert res.message.endswith("would be below min_factor = 1.02")
    with pytest.raises(TypeError, match=r"^`policy` must be a StepPolicy, got"):
        run_fake(FakeMethod(), policy={"initial_factor": 2.0})


@pytest.mark.parametrize(
    ("options", "error", "match"),
    [
        ({"start": 0.0}, ValueError, r"^`start` must be a finite number > 0, got 0\.0\.$"),
        ({"target": -1.0}, ValueError, r"^`target` must be a finite number > 0, got -1\.0\.$"),
        ({"min_factor": 1.0}, ValueError, r"^`min_factor` must be a finite number > 1, got 1\.0"),
        ({"max_steps": 0}, ValueError, r"^`max_steps` must be a positive integer, got 0\.$"),
        ({"schedule": "sometimes"}, ValueError, r"^`schedule` must be 'auto', 'off' or a seq"),
        (
            {"schedule": [1e-2, 1e-1]},
            ValueError,
            r"^`schedule` must be strictly monotone from start = 1 to target = 1e-06",
        ),
        (
            {"schedule": [10.0]},
            ValueError,
            r"^`schedule` values must lie between start = 1 and target = 1e-06, got 10\.$",
        ),
        ({"scale": "yes"}, ValueError, r"^`scale` must be 'auto', an array or None, got 'yes'\.$"),
        ({"method": "nope"}, ValueError, r"^unknown method 'nope'; expected one of collocation"),
        ({"method": 3}, TypeError, r"^`method` must be a method name or a callable"),
        ({"events": "print"}, ValueError, r"^`events` must be callable or None\.$"),
        ({"name": ""}, ValueError, r"^`name` must be a non-empty string, got ''\.$"),
        (
            {"display_scale": 0.0},
            ValueError,
            r"^`display_scale` must be a finite number > 0, got 0\.0\.$",
        ),
        (
            {"intermediate_tol": 0.0},
            ValueError,
            r"^`intermediate_tol` must be a finite number > 0 or None, got 0\.0\.$",
        ),
    ],
)
def test_input_validation(options, error, match):
    args = {"start": 1.0, "target": 1e-6}
    for key in ("start", "target"):
        args[key] = options.pop(key, args[key])
    with pytest.raises(error, match=match):
        _continue(fake_family, args["start"], args["target"], T0, Y0, **options)


def test_family_must_return_a_bvp():
    with pytest.raises(TypeError, match=r"^family\(p\) must return a flexbvp\.solvers\.BVP"):
        _continue(lambda p: None, 1.0, 1e-6, T0, Y0, method=FakeMethod())


def test_unknown_method_option_is_an_error():
    # one clear message naming the option and the method (flexbvp.solvers.solve_bvp's rule)
    case = boundary_layer(1e-1)
    with pytest.raises(ValueError, match="method='collocation' does not take the option.*bogus"):
        _continue(layer_family, 1e-1, 1e-2, case.t_guess, case.y_guess, bogus=1)


# --- tolerances, node budget and predictor, with a fake method -----------------------------------


def test_intermediate_solves_are_loose_and_the_target_is_tol():
    # 0.5 -> 1e-3 is tried directly and fails (too far): it is subdivided before the target is
    # tried again
    method = FakeMethod(max_factor=4.0)
    res = run_fake(method, target=1e-3, tol=1e-8, schedule=[0.5])
    assert res.success
    assert method.calls[:3] == [1.0, 0.5, 1e-3] and not res.steps[2].success
    # the start and every step before the target at INTERMEDIATE_TOL; every attempt at the
    # target at tol
    expected = [1e-8 if p == 1e-3 else INTERMEDIATE_TOL for p in method.calls]
    assert method.tols == expected == [s.tol for s in res.steps]
    assert method.calls.count(1e-3) >= 2 and INTERMEDIATE_TOL == 1e-3
    # a tol looser than INTERMEDIATE_TOL is used throughout
    method = FakeMethod()
    run_fake(method, tol=1e-2)
    assert set(method.tols) == {1e-2}
    # intermediate_tol chosen
    method = FakeMethod()
    run_fake(method, tol=1e-8, intermediate_tol=1e-5)
    assert method.tols == [1e-5] * (len(method.calls) - 1) + [1e-8]
    # schedule="off": the one solve is at the target
    method = FakeMethod()
    run_fake(method, schedule="off", tol=1e-8)
    assert method.tols == [1e-8]


@pytest.mark.parametrize(("max_nodes", "m"), [(100000, 1001), (20000, 1001), (100000, 11)])
def test_node_budget_per_step(max_nodes, m):
    # remesh=False: every guess is on the m nodes of the start
    method = FakeMethod()
    t, y = np.linspace(0.0, 1.0, m), np.ones((1, m))
    res = _continue(
        fake_family, 1.0, 1e-6, t, y, method=method, tol=TOL, max_nodes=max_nodes, remesh=False
    )
    assert res.success
    assert method.budgets == [s.max_nodes for s in res.steps]
    between = min(max_nodes, max(NODE_BUDGET_FLOOR, NODE_BUDGET_GROWTH * m))
    # the target's step also tightens the tolerance 1e-3 -> 1e-6, which takes 1000^(1/4) = 5.6
    # times the nodes by itself (for m = 1001: 28146 nodes)
    last = min(max_nodes, max(NODE_BUDGET_FLOOR, math.ceil(NODE_BUDGET_GROWTH * m * 1000**0.25)))
    assert method.budgets == [max_nodes] + [between] * (len(res.steps) - 2) + [last]
    assert {(100000, 1001): 28146, (20000, 1001): 20000, (100000, 11): NODE_BUDGET_FLOOR}[
        max_nodes, m
    ] == last


def test_step_out_of_budget_is_shrunk_then_retried_with_the_last_chances_budget():
    # Every p below 1 (the start) needs 3000 nodes: more than the budget of a step from 11
    # nodes (NODE_BUDGET_FLOOR), less than a last chance's (LAST_CHANCE_MIN_NODES).
    method = FakeMethod(needs_nodes=3000)
    res = run_fake(method, target=0.5)
    assert res.success, res.message
    steps = res.steps
    assert steps[0].max_nodes == 100000 and steps[0].success
    retries = 0
    for i, step in enumerate(steps[1:], start=1):
        last_chance = math.sqrt(step.factor) < 1.02
        if step.max_nodes == NODE_BUDGET_FLOOR:
            assert not step.success and step.message == NODES_EXCEEDED
            # a failure that can still be shrunk is shrunk; else the step is retried at once
            retried = steps[i + 1].p == step.p and steps[i + 1].max_nodes == LAST_CHANCE_MIN_NODES
            assert retried == last_chance
        else:
            # only ever a retry of the solve just before, with everything else the same
            assert step.max_nodes == LAST_CHANCE_MIN_NODES and step.success
            prev = steps[i - 1]
            assert (prev.p, prev.factor, prev.tol) == (step.p, step.factor, step.tol)
            retries += 1
    assert retries >= 2
    # the factors of the first steps: 2 and its square roots, down to the last chance
    assert [s.factor for s in steps[1:7]] == pytest.approx([2 ** (0.5**k) for k in range(6)])
    assert steps[6].max_nodes == NODE_BUDGET_FLOOR and steps[7].max_nodes == LAST_CHANCE_MIN_NODES


def test_retry_counts_against_max_steps():
    # 1 -> 0.99 is a factor 1.0101, below min_factor**2: it is retried at once
    method = FakeMethod(needs_nodes=3000)
    res = run_fake(method, target=0.99)
    assert res.success
    assert list(zip(method.calls, method.budgets, strict=True)) == [
        (1.0, 100000),
        (0.99, NODE_BUDGET_FLOOR),
        (0.99, LAST_CHANCE_MIN_NODES),
    ]
    method = FakeMethod(needs_nodes=3000)
    res = run_fake(method, target=0.99, max_steps=2)
    assert not res.success and len(res.steps) == 2
    assert res.message == "continuation stopped after max_steps = 2 solves at p = 1 (target 0.99)"


def test_no_retry_when_the_budget_is_all_of_max_nodes():
    method = FakeMethod(needs_nodes=3000)
    res = run_fake(method, target=0.99, max_nodes=NODE_BUDGET_FLOOR)
    assert not res.success
    assert method.budgets == [NODE_BUDGET_FLOOR, NODE_BUDGET_FLOOR]
    assert res.message.startswith(
        "continuation stalled at p = 1 (target 0.99): the step to p = 0.99 failed "
        f"({NODES_EXCEEDED})"
    )


def log_linear(t, p):
    """A solution that depends linearly on log p (and not polynomially on t)."""
    t = np.asarray(t, dtype=float)
    return (math.log(p) * np.cos(3 * t) + np.exp(t))[None, :]


def log_linear_family(p):
    # fun is y' of the exact solution, which is all the driver evaluates it at
    rhs = lambda t, y, q: (-3 * math.log(q) * np.sin(3 * t) + np.exp(t))[None, :]  # noqa: E731
    return BVP(fun=Tag(p, rhs), bc=lambda ya, yb: ya, a=0.0, b=1.0, n=1)


def test_secant_prediction_is_exact_for_a_solution_linear_in_log_p():
    method = FakeMethod(max_factor=4.0, exact=log_linear)
    res = _continue(log_linear_family, 1.0, 1e-6, T0, Y0, method=method, tol=TOL)
    assert res.success, res.message
    converged = 0
    for step, (t, y) in zip(res.steps, method.guesses, strict=True):
        # the prediction needs two converged solutions, the start counts
        assert step.predicted == (converged >= 2)
        if step.predicted:
            assert_allclose(y, log_linear(t, step.p), rtol=0, atol=1e-12)
        converged += step.success
    assert sum(s.predicted for s in res.steps) >= 5


def test_short_of_a_failed_value_every_step_starts_on_the_last_solutions_own_mesh():
    # From 25 nodes of a smooth solution, coarsen gives 11 or 12 (a small mesh); every
    # step of factor > 4 fails. After a failure of the method, the retreat and the steps back to
    # the value that failed start on the last solution's own mesh; past that value the steps
    # are re-meshed again (a coarsened mesh can under-resolve layers that sharpen along the
    # path, and each return to the failed value on it failed again: docs/solver.md, "Warm
    # start and re-meshing").
    t_fine, target = np.linspace(0.0, 1.0, 25), 1e-6
    method = FakeMethod(max_factor=4.0, exact=log_linear)
    res = _continue(
        log_linear_family, 1.0, target, t_fine, log_linear(t_fine, 1.0), method=method, tol=TOL
    )
    assert res.success, res.message
    steps, guesses = res.steps, [t for t, _ in method.guesses]
    assert not steps[1].success and guesses[1].size < t_fine.size / 2  # re-meshed, rejected
    assert steps[2].success and np.array_equal(guesses[2], t_fine)  # the retreat
    assert steps[3].p == steps[1].p and steps[3].success  # back at the failed value ...
    assert np.array_equal(guesses[3], t_fine)  # ... on the same own mesh
    assert guesses[4].size < t_fine.size / 2  # past it: re-meshed
    # the rule over the whole walk
    accepted_p, accepted_mesh, failed, checked = 1.0, t_fine, None, 0
    for i, step in enumerate(steps[1:], start=1):
        tightens = step.tol < INTERMEDIATE_TOL
        short = failed is not None and abs(math.log(target / accepted_p)) > abs(
            math.log(target / failed)
        )
        if short and not tightens:
            assert np.array_equal(guesses[i], accepted_mesh), i
            checked += 1
        if step.success:
            accepted_p, accepted_mesh = step.p, guesses[i]
        elif step.did_not_converge:
            failed = step.p
    assert checked >= 8


def test_an_own_mesh_far_finer_than_the_re_meshed_one_is_not_kept():
    # 1201 nodes where coarsen gives 11: more than OWN_MESH_MOST times and more than a step's
    # least node budget, so even the retreat from a failure is re-meshed (a mesh refined far
    # beyond the solution's needs, as a last chance's can be, would only make every later step
    # dearer)
    t_fine = np.linspace(0.0, 1.0, 1201)
    assert t_fine.size > NODE_BUDGET_FLOOR
    method = FakeMethod(max_factor=4.0, exact=log_linear)
    res = _continue(
        log_linear_family, 1.0, 1e-6, t_fine, log_linear(t_fine, 1.0), method=method, tol=TOL
    )
    assert res.success, res.message
    steps, guesses = res.steps, [t for t, _ in method.guesses]
    assert not steps[1].success and steps[1].did_not_converge
    assert t_fine.size > OWN_MESH_MOST * guesses[2].size  # the retreat, re-meshed


def test_a_step_after_one_out_of_nodes_is_re_meshed_as_ever():
    # every p below 1 needs 3000 nodes, more than a step's budget from the coarsened mesh: the
    # failures are the budget's, not Newton's, and the next trial is re-meshed, not started on
    # the 401 nodes of the start (which would only raise the next step's budget)
    t_fine = np.linspace(0.0, 1.0, 401)
    method = FakeMethod(needs_nodes=3000, exact=log_linear)
    res = _continue(
        log_linear_family, 1.0, 1e-2, t_fine, log_linear(t_fine, 1.0), method=method, tol=TOL
    )
    steps, guesses = res.steps, [t for t, _ in method.guesses]
    assert not steps[1].success and steps[1].out_of_nodes and steps[2].p != steps[1].p
    assert guesses[1].size < t_fine.size / 4 and guesses[2].size < t_fine.size / 4


def test_secant_prediction_is_capped_at_two_steps_ahead():
    # 0.9 -> 1e-3 is 65 times the step 1 -> 0.9 in log p: extrapolated only twice that step,
    # which for this solution is exactly the solution at 0.9 * 0.9**2
    method = FakeMethod(exact=log_linear)
    res = _continue(log_linear_family, 1.0, 1e-3, T0, Y0, method=method, tol=TOL, schedule=[0.9])
    assert res.success
    assert [s.predicted for s in res.steps] == [False, False, True]
    t, y = method.guesses[2]
    assert_allclose(y, log_linear(t, 0.9**3), rtol=0, atol=1e-12)


def root_family(p):
    # exact y = sqrt(p) (1 + t); fun goes through sqrt(y) and, like the arm's kinematics at a
    # point it cannot reach, is NaN for y < 0
    rhs = lambda t, y, q: np.sqrt(y) ** 2 / (1 + t)  # noqa: E731
    return BVP(fun=Tag(p, rhs), bc=lambda ya, yb: ya, a=0.0, b=1.0, n=1)


def root_exact(t, p):
    return math.sqrt(p) * (1 + np.asarray(t, dtype=float))[None, :]


def test_secant_prediction_skipped_where_fun_is_not_finite():
    # 1 -> 0.1 -> 0.01: the secant gives (2 sqrt(0.1) - 1) (1 + t) < 0 at 0.01, where fun is
    # NaN: the plain warm start, the solution at 0.1, is the guess
    method = FakeMethod(exact=root_exact)
    res = _continue(root_family, 1.0, 1e-2, T0, Y0, method=method, schedule=[0.1])
    assert res.success
    assert [s.predicted for s in res.steps] == [False, False, False]
    t, y = method.guesses[2]
    assert_allclose(y, root_exact(t, 0.1), rtol=1e-12)
    # 1 -> 0.5 -> 0.25: the secant stays in the domain and is used: (2 sqrt(0.5) - 1) (1 + t)
    method = FakeMethod(exact=root_exact)
    res = _continue(root_family, 1.0, 0.25, T0, Y0, method=method, schedule=[0.5])
    assert res.success
    assert [s.predicted for s in res.steps] == [False, False, True]
    t, y = method.guesses[2]
    assert_allclose(y, (2 * math.sqrt(0.5) - 1) * (1 + t)[None, :], rtol=1e-12)


# --- mesh.coarsen --------------------------------------------------------------------------------


def test_coarsen_keeps_what_the_solution_needs():
    case = boundary_layer(1e-4)
    fine = solve(case.bvp, case.t_guess, case.y_guess, tol=TOL)
    t_new, y_new = coarsen(fine.t, fine.y, fine.extra["yp"])
    assert t_new[0] == 0.0 and t_new[-1] == 1.0
    assert np.all(np.diff(t_new) > 0)
    assert t_new.size < 0.8 * fine.nodes  # measured 268 of 376
    assert_allclose(y_new, fine.sol(t_new), rtol=1e-12, atol=1e-12)
    # The coarse mesh meets the tolerance as it is: one iteration, no node inserted.
    again = solve(case.bvp, t_new, y_new, tol=TOL)
    assert again.success
    assert again.niter == 1 and again.nodes == t_new.size


def test_coarsen_from_interpolant_equals_from_derivatives():
    case = boundary_layer(1e-3)
    fine = solve(case.bvp, case.t_guess, case.y_guess, tol=TOL)
    t_a, y_a = coarsen(fine.t, fine.y, fine.extra["yp"])
    t_b, y_b = coarsen(fine.t, fine.y, fine.sol)
    # The two estimates of the third derivative differ by rounding only (measured: nodes
    # within 3e-8, against a smallest interval of 6e-4).
    assert t_a.size == t_b.size
    assert_allclose(t_b, t_a, rtol=0, atol=1e-6)
    assert_allclose(y_b, fine.sol(t_b), rtol=1e-12, atol=1e-12)


def test_coarsen_target_and_min_nodes():
    case = boundary_layer(1e-3)
    fine = solve(case.bvp, case.t_guess, case.y_guess, tol=TOL)
    t_new, _ = coarsen(fine.t, fine.y, fine.extra["yp"], target_nodes=40)
    assert t_new.size == 40
    # most of the 40 nodes go into the layer (width sqrt(1e-3) = 0.03 at t = 0)
    assert np.sum(t_new < 0.2) > 20
    # a cubic needs nothing but the interval bound
    t = np.linspace(0.0, 1.0, 30)
    y = np.vstack([t**3, 3 * t**2])
    t_cubic, _ = coarsen(t, y, np.vstack([3 * t**2, 6 * t]), min_nodes=7)
    assert_allclose(t_cubic, np.linspace(0.0, 1.0, 7))
    with pytest.raises(ValueError, match=r"^`yp` is expected to have shape \(2, 30\), but has"):
        coarsen(t, y, y[:, :-1])
    with pytest.raises(ValueError, match=r"^`target_nodes` \(5\) is smaller than `min_nodes`"):
        coarsen(t, y, y, target_nodes=5)


def test_coarsen_with_tol_comes_back_to_what_the_solution_needs():
    case = boundary_layer(1e-4)
    direct = solve(case.bvp, case.t_guess, case.y_guess, tol=TOL)
    counts = []
    for tighter in (1e-7, 1e-8):  # over-resolved meshes, 1268 and 3375 nodes against 376
        fine = solve(case.bvp, case.t_guess, case.y_guess, tol=tighter)
        t_new, y_new = coarsen(fine.t, fine.y, fine.extra["yp"], tol=TOL)
        counts.append(t_new.size)
        assert_allclose(y_new, fine.sol(t_new), rtol=1e-12, atol=1e-12)
        # every interval within (b - a) / (min_nodes - 1) = 0.1 also when the count is tol's
        assert np.max(np.diff(t_new)) <= 0.1 * (1 + 1e-12)
        # without tol the count is held to the fine mesh's worst residual: most nodes stay
        t_kept, _ = coarsen(fine.t, fine.y, fine.extra["yp"])
        assert t_kept.size > 0.8 * fine.nodes
        # the re-solve from the coarsened mesh at tol: one iteration, no node inserted, and the
        # closed form to tol
        again = solve(case.bvp, t_new, y_new, tol=TOL)
        assert again.success
        assert again.niter == 1 and again.nodes == t_new.size
        assert_matches(case.exact, again.sol, check_grid(0.0, 1.0, layer_at=0.0), TOL)
    # the same count however far over-resolved (measured 286, 285), and no more than a direct
    # solve at tol from the plain guess takes (376: solve_bvp over-refines the layer)
    assert abs(counts[0] - counts[1]) <= 0.04 * counts[0]
    assert 0.6 * direct.nodes <= counts[0] <= direct.nodes
    # a mesh that does not meet a tighter tol is redistributed, never refined
    t_same, _ = coarsen(direct.t, direct.y, direct.extra["yp"], tol=1e-9)
    assert t_same.size <= direct.nodes


def test_coarsen_refines_a_loose_solution_to_the_mesh_of_a_tighter_tol():
    # boundary_layer(1e-4) solved to 1e-3 (62 nodes), then to TOL = 1e-6: from its own mesh
    # solve_bvp refines in several iterations (measured 4, to 298 nodes); from the mesh the
    # residual model predicts for TOL, the re-solve needs one and inserts nothing
    case = boundary_layer(1e-4)
    loose = solve(case.bvp, case.t_guess, case.y_guess, tol=1e-3)
    assert loose.success
    from_loose = solve(case.bvp, loose.t, loose.y, tol=TOL)
    t_new, y_new = coarsen(loose.t, loose.y, loose.extra["yp"], tol=TOL, max_nodes=100000)
    assert t_new.size > 3 * loose.nodes
    assert_allclose(y_new, loose.sol(t_new), rtol=1e-12, atol=1e-12)
    again = solve(case.bvp, t_new, y_new, tol=TOL)
    assert again.success
    assert again.niter == 1 < from_loose.niter
    assert again.nodes == t_new.size
    assert_matches(case.exact, again.sol, check_grid(0.0, 1.0, layer_at=0.0), TOL)
    # max_nodes caps the refinement; below the given nodes it caps nothing
    capped, _ = coarsen(loose.t, loose.y, loose.extra["yp"], tol=TOL, max_nodes=100)
    assert capped.size == 100
    kept, _ = coarsen(loose.t, loose.y, loose.extra["yp"], tol=TOL, max_nodes=10)
    assert kept.size == loose.nodes


def test_a_work_bound_ends_the_continuation_between_steps():
    method = FakeMethod(max_factor=4.0)
    free = run_fake(method)
    assert free.success
    # work: nodes times iterations over the solves (the fake takes one iteration per solve)
    assert free.work == sum(s.nodes * s.niter for s in free.steps)
    bound = free.work // 2
    res = run_fake(FakeMethod(max_factor=4.0), max_work=bound)
    assert not res.success and res.parameter is not None and res.parameter > 1e-6
    assert res.message.startswith(f"the work bound ({bound} node-iterations) ended")
    # no step starts once the work exceeds the bound: the last one started within it
    assert res.work > bound >= res.work - res.steps[-1].nodes * res.steps[-1].niter


# --- initial_guess.forward_guess --------------------------------------------------------------


def oscillator(t, x):
    return np.array([x[1], -x[0]])


def test_forward_guess_integrates_and_appends_zero_costates():
    t, y = forward_guess(
        oscillator, [1.0, 0.0], 0.0, 2 * np.pi, n_costates=2, nodes=21, rtol=1e-8, atol=1e-10
    )
    assert t.shape == (21,) and y.shape == (4, 21)
    assert t[0] == 0.0 and t[-1] == 2 * np.pi
    # exact: cos t, -sin t; rtol 1e-8 over one period leaves well under 1e-6
    assert_allclose(y[0], np.cos(t), atol=1e-6)
    assert_allclose(y[1], -np.sin(t), atol=1e-6)
    assert np.all(y[2:] == 0.0)


def test_forward_guess_is_a_good_start_for_the_linear_quadratic_case():
    case = linear_quadratic()
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    t, y = forward_guess(lambda s, x: A @ x, [1.0, 0.0], 0.0, 2.0, n_costates=2)
    res = solve(case.bvp, t, y, tol=TOL)
    assert res.success
    assert_matches(case.exact, res.sol, check_grid(0.0, 2.0), TOL)


def test_forward_guess_singular_reduction_located_with_partial_guess():
    def xdot(t, x):
        if t > 0.5:
            raise SingularReductionError("the dependent-joint block lost rank")
        return oscillator(t, x)

    with pytest.raises(
        SingularReductionError, match=r"^the guess integration stopped at t = 0\.5 "
    ) as info:
        forward_guess(xdot, [1.0, 0.0], 0.0, 2.0, n_costates=2, nodes=11)
    err = info.value
    assert err.time == pytest.approx(0.5, abs=1e-8)  # located to 1e-9 (b - a)
    t, y = err.partial
    assert_allclose(t, [0.0, 0.2, 0.4])
    assert y.shape == (4, 3)
    assert_allclose(y[0], np.cos(t), atol=1e-6)


def test_forward_guess_blow_up_is_an_integration_error():
    # x' = x^2, x(0) = 1: x = 1 / (1 - t) blows up at t = 1
    with pytest.raises(IntegrationError, match=r"^the guess integration stopped at t = 1 ") as info:
        forward_guess(lambda t, x: x**2, [1.0], 0.0, 2.0, n_costates=1, nodes=11)
    assert info.value.time == pytest.approx(1.0, abs=1e-6)
    t, y = info.value.partial
    assert_allclose(t, np.linspace(0.0, 1.0, 6))
    assert_allclose(y[0, :-1], 1 / (1 - t[:-1]), rtol=1e-6)


def test_forward_guess_validates_xdot():
    with pytest.raises(ValueError, match=r"^xdot returned shape \(3,\), expected \(2,\)$"):
        forward_guess(lambda t, x: np.zeros(3), [1.0, 0.0], 0.0, 1.0, n_costates=2)
    with pytest.raises(ValueError, match=r"^`nodes` must be an integer >= 2, got 1\.$"):
        forward_guess(oscillator, [1.0, 0.0], 0.0, 1.0, n_costates=2, nodes=1)


# --- method: auto's fallback ---------------------------------------------------------------------


def test_the_fallback_shoots_from_the_first_guess_when_collocations_iterate_fails():
    """Collocation converges at the start (its iterate: y = 7) and fails every step after it;
    shooting fails from any guess holding that iterate and converges from the first guess
    (y = 1): the fallback must end converged, by shooting from the guess."""
    from flexbvp.solvers.auto import continue_with_fallback

    def solution(ok, t, y, message):
        return BVPSolution(ok, 0 if ok else 1, message, t, y, None, "fake", niter=1, nodes=t.size)

    def collocation(bvp, t, y, *, tol, max_nodes):
        ok = bvp.fun.p == 10.0
        return solution(ok, t, 7.0 * np.ones_like(y), "ok" if ok else "too far")

    def shooting(bvp, t, y, *, tol, max_nodes):
        ok = not np.any(np.asarray(y) == 7.0)
        return solution(ok, t, np.array(y), "ok" if ok else "astray")

    settings = ContinuationSettings(
        method=collocation, fallback_method=shooting, fallback_options={}, remesh=False
    )
    outcome = continue_with_fallback(fake_family, 10.0, T0, Y0, settings)
    assert outcome.result.success and outcome.method == "shooting"
    assert outcome.fallback.endswith("that failed, and shooting from the first guess was tried")
    # the steps of all three runs, collocation's first
    assert outcome.result.steps[0].message == "ok" and not outcome.result.steps[1].success


def _domain_family(p):
    """``y' = sqrt(2 - (p - y)) - sqrt(2)``, ``y(0) = p``: the solution is ``y = p``, and the
    right-hand side is real only where ``y > p - 2`` — like a limit's barrier, which is finite
    only inside its bound. A step of more than 2 from a converged ``y = p0`` starts from a guess
    outside that domain."""

    def fun(t, y):
        with np.errstate(invalid="ignore"):
            return np.sqrt(2.0 - (p - y)) - math.sqrt(2.0)

    def fun_jac(t, y):
        with np.errstate(invalid="ignore", divide="ignore"):
            return (0.5 / np.sqrt(2.0 - (p - y)))[None, :, :]

    return BVP(
        fun=fun,
        bc=lambda ya, yb: np.array([ya[0] - p]),
        fun_jac=fun_jac,
        bc_jac=lambda ya, yb: (np.array([[1.0]]), np.array([[0.0]])),
        n=1,
        a=0.0,
        b=1.0,
    )


def test_a_guess_outside_the_problems_domain_is_a_failed_step():
    # the first step (factor 10, cut to the target 8) starts from y = 1, where the right-hand side
    # is not real: a failed step that the step control shortens, not a ValueError
    t = np.linspace(0.0, 1.0, 11)
    events = []
    res = _continue(_domain_family, 1.0, 8.0, t, np.ones((1, t.size)), events=events.append)
    assert res.success, res.message
    assert_allclose(res.solution.sol(t)[0], 8.0, rtol=1e-10)
    failed = [s for s in res.steps if not s.success]
    assert failed and all("non-finite values at the guess" in s.message for s in failed)
    assert res.steps[1].p == 8.0 and not res.steps[1].success
    assert any(e.outcome == "failed" for e in events)

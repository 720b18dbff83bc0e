"""The graph derivatives of flexbvp.codegen.differentiate against SymPy's own ``diff``.

The generated necessary conditions take their first and second derivatives over a shared
expression graph (forward Jacobians, a reverse-mode gradient, a forward pass over that); here
each is compared with ``sympy.diff`` of the expanded expression, the independent reference,
on random expressions built of what the arm model consists of (sums, products, powers, sin,
cos), evaluated at random points.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from flexbvp.codegen.differentiate import (
    directional_derivative,
    forward_jacobian,
    reverse_gradient,
    shared_graph,
)

X = sp.symbols("x0:4", real=True)
C = sp.symbols("c0:2", real=True)  # constants: not differentiated


def _leaves():
    return st.sampled_from(list(X) + list(C) + [sp.Integer(2), sp.Rational(1, 3)])


def _expressions():
    return st.recursive(
        _leaves(),
        lambda inner: st.one_of(
            st.tuples(inner, inner).map(lambda ab: ab[0] + ab[1]),
            st.tuples(inner, inner).map(lambda ab: ab[0] * ab[1]),
            inner.map(sp.sin),
            inner.map(sp.cos),
            inner.map(lambda a: a**2),
        ),
        max_leaves=12,
    )


def _evaluate(assignments, expressions, point):
    """Numbers of ``expressions`` after the ``assignments``, at ``point`` (symbol -> value)."""
    values = dict(point)
    for symbol, expression in assignments:
        values[symbol] = float(sp.sympify(expression).subs(values))
    return np.array([float(sp.sympify(e).subs(values)) for e in expressions])


def _point(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    values = rng.uniform(-1.5, 1.5, len(X) + len(C))
    return {s: float(v) for s, v in zip(X + C, values, strict=True)}


@settings(max_examples=25, deadline=None, derandomize=True)
@given(st.lists(_expressions(), min_size=1, max_size=3), st.integers(0, 2**16))
def test_reverse_gradient_and_its_forward_hessian_equal_sympy_diff(outputs, seed):
    weights = sp.symbols(f"w0:{len(outputs)}", real=True)
    graph, reduced = shared_graph(outputs)
    scalar = sp.Add(*(w * r for w, r in zip(weights, reduced, strict=True)))
    adjoints, gradient = reverse_gradient(graph, scalar, X)
    hessian_graph, hessian = forward_jacobian(list(graph) + adjoints, gradient, X)

    expanded = sp.Add(*(w * e for w, e in zip(weights, outputs, strict=True)))
    point = _point(seed)
    point.update({w: 0.5 + i for i, w in enumerate(weights)})
    expected_gradient = [sp.diff(expanded, v) for v in X]
    expected_hessian = [sp.diff(g, v) for g in expected_gradient for v in X]
    got_gradient = _evaluate(list(graph) + adjoints, gradient, point)
    got_hessian = _evaluate(hessian_graph, [h for row in hessian for h in row], point)
    np.testing.assert_allclose(got_gradient, _evaluate([], expected_gradient, point), atol=1e-12)
    np.testing.assert_allclose(got_hessian, _evaluate([], expected_hessian, point), atol=1e-11)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(_expressions(), st.integers(0, 2**16))
def test_directional_derivative_is_the_gradient_along_the_direction(expression, seed):
    direction = sp.symbols("v0:4", real=True)
    point = _point(seed)
    point.update({v: 0.3 * (i - 1.5) for i, v in enumerate(direction)})
    got = _evaluate([], [directional_derivative(expression, X, direction)], point)
    expected = sp.Add(*(sp.diff(expression, x) * v for x, v in zip(X, direction, strict=True)))
    np.testing.assert_allclose(got, _evaluate([], [expected], point), atol=1e-12)


def test_a_constant_output_has_a_zero_gradient_and_no_adjoints():
    graph, reduced = shared_graph([C[0] * C[1] + sp.sin(C[0])])
    adjoints, gradient = reverse_gradient(graph, reduced[0], X)
    assert gradient == [0, 0, 0, 0]
    assert adjoints == []


@pytest.mark.parametrize("variables", [X[:2], X])
def test_the_gradient_of_a_shared_quantity_sums_over_its_users(variables):
    # s = x0 x1 is used twice: d/dx0 (sin(s) + s^2) = cos(s) x1 + 2 s x1
    s = sp.Symbol("s", real=True)
    graph = [(s, X[0] * X[1])]
    adjoints, gradient = reverse_gradient(graph, sp.sin(s) + s**2, variables)
    assert len(adjoints) == 1
    point = _point(3)
    product = X[0] * X[1]
    expected = sp.cos(product) * X[1] + 2 * product * X[1]
    got = _evaluate(graph + adjoints, gradient[:1], point)
    np.testing.assert_allclose(got, _evaluate([], [expected], point), atol=1e-13)

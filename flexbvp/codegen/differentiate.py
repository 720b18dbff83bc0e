"""Derivatives taken over a shared expression graph instead of over expanded expressions.

Differentiating a large SymPy expression term by term repeats the work for every shared
subexpression and every variable: the Hessian of the costate terms of a three-link arm took
minutes that way. Here the expressions are first reduced by common-subexpression elimination
to a sequence of small assignments ``s_k = f_k(arguments, s_1..s_{k-1})``; forward-mode
differentiation then gives each ``s_k`` one new symbol per variable it depends on,
``ds_k/dv = sum_a (df_k/da) (da/dv)``, where every local derivative ``df_k/da`` is of a small
expression. The result is exact (symbolic) and its size grows linearly with the graph times the
number of variables, not with the size of the expanded expressions.
"""

from __future__ import annotations

import sympy as sp


class _Names:
    def __init__(self, prefix: str):
        self.prefix = prefix
        self.count = 0

    def __call__(self) -> sp.Symbol:
        self.count += 1
        return sp.Symbol(f"{self.prefix}{self.count}", real=True)


def forward_jacobian(assignments, outputs, variables, prefix="_d"):
    """Jacobian of ``outputs`` in ``variables``, over the graph ``assignments``.

    Parameters
    ----------
    assignments : sequence of (Symbol, Expr)
        Intermediate quantities in evaluation order; ``outputs`` and later assignments may
        use their symbols.
    outputs : sequence of Expr
    variables : sequence of Symbol

    Returns
    -------
    new_assignments : list of (Symbol, Expr)
        ``assignments`` with the derivative symbols interleaved, each right after the quantity
        it differentiates (so the list stays in evaluation order).
    jacobian : list of list of Expr
        ``jacobian[i][j] = d outputs[i] / d variables[j]`` in terms of those symbols.
    """
    index = {v: j for j, v in enumerate(variables)}
    # symbol -> {variable index: symbol of its derivative}; the variables map to themselves
    derivative: dict = {v: {j: _ONE} for v, j in index.items()}
    new_symbol = _Names(prefix)

    def gradient(expression) -> dict:
        """``{j: d expression / d variables[j]}``, the zeros left out."""
        terms: dict = {}
        for atom, local in local_derivatives(expression, derivative).items():
            for j, d in derivative[atom].items():
                terms.setdefault(j, []).append(local if d is _ONE else local * d)
        return {j: sp.Add(*parts) for j, parts in terms.items()}

    new_assignments = []
    for symbol, expression in assignments:
        new_assignments.append((symbol, expression))
        entries = {}
        for j, value in gradient(expression).items():
            if value == 0:
                continue
            name = new_symbol()
            new_assignments.append((name, value))
            entries[j] = name
        derivative[symbol] = entries
    jacobian = []
    for output in outputs:
        row = gradient(sp.sympify(output))
        jacobian.append([row.get(j, sp.Integer(0)) for j in range(len(variables))])
    return new_assignments, jacobian


_ONE = sp.Integer(1)


def reverse_gradient(assignments, output, variables, prefix="_b"):
    """Gradient of the scalar ``output`` in ``variables`` by reverse accumulation over the graph.

    Each quantity ``s_k`` gets one adjoint ``b_k = d output / d s_k = sum over its users u of
    b_u (du/ds_k)``, taken from the last assignment back to the first: one new symbol per
    quantity, where the forward mode of :func:`forward_jacobian` needs one per quantity and
    variable. A Hessian is then one forward pass over this gradient's graph, of the size of
    the graph times the number of variables, instead of a forward pass over a forward pass,
    which grows with the square of the number of variables.

    Returns
    -------
    adjoint_assignments : list of (Symbol, Expr)
        The adjoints in evaluation order, to follow ``assignments``.
    gradient : list of Expr
        ``d output / d variables[j]`` in terms of those symbols.
    """
    relevant = {symbol: True for symbol, _ in assignments}
    relevant.update({v: True for v in variables})
    contributions: dict = {}

    def spread(adjoint, expression) -> None:
        for atom, local in local_derivatives(expression, relevant).items():
            contributions.setdefault(atom, []).append(local if adjoint is _ONE else adjoint * local)

    spread(_ONE, sp.sympify(output))
    new_symbol = _Names(prefix)
    adjoint_assignments = []
    for symbol, expression in reversed(assignments):
        parts = contributions.pop(symbol, None)
        if not parts:
            continue
        adjoint = new_symbol()
        adjoint_assignments.append((adjoint, sp.Add(*parts)))
        spread(adjoint, expression)
    gradient = [sp.Add(*contributions.get(v, ())) for v in variables]
    return adjoint_assignments, gradient


def local_derivatives(expression, relevant) -> dict:
    """``{atom: d expression / d atom}`` for the symbols of ``expression`` that ``relevant``
    holds with a non-empty entry, the zeros left out.

    One walk of the expression tree, each subexpression visited once, by the rules of the
    operations the model's expressions consist of (sums, products, powers, sin, cos); anything
    else goes to ``sympy.diff``. SymPy's own ``diff`` on every atom in turn asks every
    subexpression for its free symbols and assumptions again, which made these derivatives
    the bulk of a cold derivation of a three-link arm.
    """
    memo: dict = {}

    def walk(node) -> dict:
        known = memo.get(node)
        if known is not None:
            return known
        if node.is_Symbol:
            result = {node: _ONE} if relevant.get(node) else {}
        elif node.is_Number or not node.args:
            result = {}
        elif node.is_Add:
            result = _summed(walk(arg) for arg in node.args)
        elif node.is_Mul:
            args = node.args
            parts = []
            for i, arg in enumerate(args):
                inner = walk(arg)
                if inner:
                    rest = sp.Mul(*(args[:i] + args[i + 1 :]))
                    parts.append({a: rest * d for a, d in inner.items()})
            result = _summed(parts)
        elif node.is_Pow:
            base, exponent = node.args
            inner_base, inner_exponent = walk(base), walk(exponent)
            if not inner_exponent:
                factor = exponent * base ** (exponent - 1)
                result = {a: factor * d for a, d in inner_base.items()}
            else:
                parts = [{a: node * sp.log(base) * d for a, d in inner_exponent.items()}]
                factor = node * exponent / base
                parts.append({a: factor * d for a, d in inner_base.items()})
                result = _summed(parts)
        elif isinstance(node, sp.sin | sp.cos) and len(node.args) == 1:
            (arg,) = node.args
            outer = sp.cos(arg) if isinstance(node, sp.sin) else -sp.sin(arg)
            result = {a: outer * d for a, d in walk(arg).items()}
        else:  # a function the model does not use today: SymPy's rule
            result = {}
            for atom in node.free_symbols:
                if relevant.get(atom):
                    local = sp.diff(node, atom)
                    if local != 0:
                        result[atom] = local
        memo[node] = result
        return result

    return {a: d for a, d in walk(sp.sympify(expression)).items() if d != 0}


def jacobian(expressions, variables) -> sp.Matrix:
    """``d expressions[i] / d variables[j]``, one tree walk per expression
    (:func:`local_derivatives`) instead of one ``sympy.diff`` per entry."""
    relevant = {v: True for v in variables}
    rows = []
    for expression in expressions:
        local = local_derivatives(expression, relevant)
        rows.append([local.get(v, sp.Integer(0)) for v in variables])
    return sp.Matrix(len(rows), len(variables), lambda i, j: rows[i][j])


def directional_derivative(expression, variables, direction):
    """``sum_j d expression / d variables[j] * direction[j]`` by one tree walk
    (:func:`local_derivatives`), without forming the gradient as a matrix first."""
    local = local_derivatives(expression, {v: True for v in variables})
    return sp.Add(*(local[v] * w for v, w in zip(variables, direction, strict=True) if v in local))


def _summed(parts) -> dict:
    """The sum of several ``{atom: derivative}`` maps, each sum formed once."""
    terms: dict = {}
    for part in parts:
        for atom, value in part.items():
            terms.setdefault(atom, []).append(value)
    return {a: values[0] if len(values) == 1 else sp.Add(*values) for a, values in terms.items()}


def shared_graph(outputs, prefix="_s"):
    """``(assignments, reduced outputs)`` by common-subexpression elimination."""
    replacements, reduced = sp.cse(
        list(outputs), symbols=sp.numbered_symbols(prefix, real=True), order="none"
    )
    return list(replacements), list(reduced)

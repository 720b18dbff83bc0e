"""SymPy expressions → the source of a vectorised NumPy module.

Each generated function takes a few array arguments (e.g. ``q`` of shape ``(nq, ...)``) and
the parameter vector ``p``, and returns one or more arrays of shape ``out_shape + (...)``: the
evaluation points ride along the trailing axes, as in SciPy's ``(n, m)`` convention. All
outputs of one function share one common-subexpression elimination, so a quantity and its
derivatives (generated together) compute their common parts once.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import sympy as sp
from sympy.printing.numpy import NumPyPrinter

from .statements import simplified


@dataclass(frozen=True)
class Argument:
    """An array argument: ``name`` holds the symbols ``symbols`` along its first axis."""

    name: str
    symbols: tuple


@dataclass(frozen=True)
class Output:
    """An output array: ``values`` is a nested list / Matrix / Array of expressions."""

    name: str
    values: object


@dataclass(frozen=True)
class FunctionSpec:
    """One generated function.

    ``assignments`` are ``(symbol, expression)`` pairs computed in order before the outputs
    (e.g. the intermediate quantities of a derivative taken over a shared expression graph,
    ``flexbvp.codegen.differentiate``); outputs may use their symbols.

    ``extended``: the function computes in ``numpy.longdouble`` (its arguments are converted,
    its outputs are long-double arrays, its rationals long-double quotients), for a quantity
    formed by cancellation whose round-off matters; NumPy's elementwise functions keep that
    precision (on x86-64 a 64-bit mantissa, three more digits than a double). Float literals
    stay double constants: they make the function a slightly different smooth function, not a
    noisy one.
    """

    name: str
    arguments: tuple[Argument, ...]
    outputs: tuple[Output, ...]
    doc: str = ""
    assignments: tuple = ()
    extended: bool = False


class _Printer(NumPyPrinter):
    """NumPy printer that writes ``numpy.`` module prefixes and plain float literals.

    Terms are printed in the order SymPy holds them (``order="none"``): sorting every sum into
    its canonical order was half the printing time of a three-link arm's module, and the
    generated code is not read term by term.
    """

    def __init__(self):
        super().__init__(
            {
                "fully_qualified_modules": True,
                "inline": True,
                "allow_unknown_functions": False,
                "order": "none",
            }
        )


def _code(node, fallback: _Printer, extended: bool = False) -> str:
    """Python source of ``node``: sums, products, powers, numbers, sin and cos written here
    (each term once, in SymPy's order, fully parenthesised), anything else by ``fallback``;
    ``extended``: a rational as a long-double quotient (:class:`FunctionSpec`).

    The generated modules hold tens of thousands of small expressions; SymPy's printer spends
    most of their generation on each node's precedence and term order.
    """

    def code(arg):
        return _code(arg, fallback, extended)

    if node.is_Symbol:
        return node.name
    if node.is_Integer:
        return f"({int(node)})" if node < 0 else str(int(node))
    if node.is_Rational:
        if extended:
            return f"(numpy.longdouble({int(node.p)})/{int(node.q)})"
        return f"({int(node.p)}/{int(node.q)})"
    if node.is_Float:
        value = float(node)
        return f"({value!r})" if value < 0 else repr(value)
    if node.is_Add:
        return "(" + " + ".join(code(arg) for arg in node.args) + ")"
    if node.is_Mul:
        args = list(node.args)
        if args[0] == -1:
            return "(-" + "*".join(code(arg) for arg in args[1:]) + ")"
        return "(" + "*".join(code(arg) for arg in args) + ")"
    if node.is_Pow:
        base, exponent = node.args
        printed = code(base)
        if exponent == sp.Rational(1, 2):
            return f"numpy.sqrt({printed})"
        if exponent == -sp.Rational(1, 2):
            return f"(1/numpy.sqrt({printed}))"
        return f"({printed}**{code(exponent)})"
    if isinstance(node, sp.sin | sp.cos) and len(node.args) == 1:
        name = "numpy.sin" if isinstance(node, sp.sin) else "numpy.cos"
        return f"{name}({code(node.args[0])})"
    return f"({fallback.doprint(node)})"


def _as_array(values) -> sp.Array:
    if isinstance(values, sp.MatrixBase):
        return sp.Array(values.tolist())
    return sp.Array(values)


def _check_bound(spec: FunctionSpec) -> None:
    """Every free symbol of every output must be an argument: refused here, not at run time."""
    bound = set()
    for argument in spec.arguments:
        bound.update(argument.symbols)
    for symbol, value in spec.assignments:
        unbound = sp.sympify(value).free_symbols - bound
        if unbound:
            names = ", ".join(sorted(str(s) for s in unbound))
            raise ValueError(
                f"{spec.name}: assignment {symbol} uses symbols not defined before it: {names}"
            )
        bound.add(symbol)
    for output in spec.outputs:
        free = set()
        for value in _flat(_as_array(output.values)):
            free |= sp.sympify(value).free_symbols
        unbound = free - bound
        if unbound:
            names = ", ".join(sorted(str(s) for s in unbound))
            raise ValueError(
                f"{spec.name}: output {output.name} uses symbols that are not arguments: {names}"
            )


def _flat(array: sp.Array):
    """Entries of ``array`` in C order."""
    if not array.shape:
        return [array]
    return [array[index] for index in itertools.product(*(range(size) for size in array.shape))]


def generate_function(spec: FunctionSpec, *, cse: bool = True, simplify: bool = True) -> str:
    """Python source of one vectorised function; ``simplify``: with the work done twice taken
    out of its statements (:mod:`flexbvp.codegen.statements`: the same values to the bit)."""
    _check_bound(spec)
    printer = _Printer()
    arrays = [_as_array(o.values) for o in spec.outputs]
    flat = [sp.sympify(v) for a in arrays for v in _flat(a)]
    if cse:
        replacements, reduced = sp.cse(flat, symbols=sp.numbered_symbols("_x"), order="none")
    else:
        replacements, reduced = [], flat

    lines = [f"def {spec.name}({', '.join(a.name for a in spec.arguments)}):"]
    if spec.doc:
        lines.append(f'    """{spec.doc}"""')
    real = "numpy.longdouble" if spec.extended else "float"
    point_shapes = []
    for argument in spec.arguments:
        names = [str(s) for s in argument.symbols]
        lines.append(f"    {argument.name} = numpy.asarray({argument.name}, dtype={real})")
        if argument.name != "p":
            point_shapes.append(f"{argument.name}.shape[1:]")
        if names:
            # a trailing comma keeps the unpacking valid for a single symbol
            lines.append(f"    {', '.join(names)}, = {argument.name}")
    shape = f"numpy.broadcast_shapes({', '.join(point_shapes)})" if point_shapes else "()"
    lines.append(f"    _shape = {shape}")
    statements = [
        (str(symbol), _code(sp.sympify(value), printer, spec.extended))
        for symbol, value in tuple(spec.assignments) + tuple(replacements)
    ]
    entries: list[list[tuple[str, str]]] = []  # each output's non-zero entries
    position = 0
    for output, array in zip(spec.outputs, arrays, strict=True):
        dims = tuple(array.shape)
        count = len(_flat(array))
        entries.append([])
        for flat_index in range(count):
            value = reduced[position + flat_index]
            if value == 0:
                continue
            index = _unravel(flat_index, dims)
            target = (
                f"{output.name}[{', '.join(map(str, index))}]" if dims else f"{output.name}[...]"
            )
            entries[-1].append((target, _code(value, printer, spec.extended)))
        position += count
    flat_entries = [e for each in entries for e in each]
    if simplify:
        statements, flat_entries = simplified(statements, flat_entries)
    lines.extend(f"    {target} = {value}" for target, value in statements)
    simplified_entries = iter(flat_entries)
    for output, array, each in zip(spec.outputs, arrays, entries, strict=True):
        zeros = f"numpy.zeros({tuple(array.shape)!r} + _shape"
        zeros += ", dtype=numpy.longdouble)" if spec.extended else ")"
        lines.append(f"    {output.name} = {zeros}")
        for target, value in itertools.islice(simplified_entries, len(each)):
            lines.append(f"    {target} = {value}")
    lines.append(f"    return {', '.join(o.name for o in spec.outputs)}")
    return "\n".join(lines) + "\n"


def _unravel(flat_index: int, dims: tuple) -> tuple:
    index = []
    for size in reversed(dims):
        index.append(flat_index % size)
        flat_index //= size
    return tuple(reversed(index))


def generate_module(
    specs: list[FunctionSpec], *, header: str = "", cse: bool = True, simplify: bool = True
) -> str:
    """Source of a module holding ``specs``; ``header`` goes first as comment lines."""
    parts = [header.rstrip() + "\n" if header else "", "import numpy\n\n"]
    for spec in specs:
        parts.append("\n" + generate_function(spec, cse=cse, simplify=simplify))
    return "".join(parts)


def compile_source(source: str, name: str = "flexbvp_generated") -> dict:
    """Execute generated source in a fresh namespace (used for in-memory checks in tests)."""
    namespace: dict = {"__name__": name}
    exec(compile(source, f"<{name}>", "exec"), namespace)  # noqa: S102 - our own generated code
    return namespace

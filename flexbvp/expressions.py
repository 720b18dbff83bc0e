"""Whitelisted arithmetic expressions: the numbers and tip paths of a problem file.

A problem file may write ``"pi/3"``, ``"71e9"`` or ``"sqrt(12*50e-12)"`` wherever a number is
expected, and the task's tip path as a function of time, ``"2*cos(t)"`` (or of the path parameter
``s`` in [0, 1], ``"2*cos(2*s)"``). The text is parsed with :mod:`ast` and converted node by node
into the small tree below; anything outside the whitelist is refused before anything is
evaluated. Nothing here calls ``eval``, ``exec``, ``compile`` (other than the parse itself),
``sympify`` or ``parse_expr`` on the text.

The tree is evaluated in three ways:

- :meth:`Expression.value` -- a constant, with :mod:`math` in float precision;
- :meth:`Expression.jet` -- the value and derivatives up to any order (two by default), vectorised
  over an array of times (or path parameters), by truncated Taylor-series arithmetic (this is how
  the solver gets ``X(t)``, ``X'(t)`` and ``X''(t)``, or ``X(s)`` and its derivatives up to the
  fourth, without importing SymPy);
- :meth:`Expression.to_sympy` -- the same tree as a SymPy expression (SymPy is imported there
  only).
"""

from __future__ import annotations

import ast
import math
import numbers
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .exceptions import ExpressionError

if TYPE_CHECKING:
    import sympy

__all__ = [
    "ALLOWED",
    "FUNCTIONS",
    "BinaryOp",
    "Call",
    "Constant",
    "Expression",
    "Number",
    "Time",
    "UnaryOp",
    "decimal_digits",
    "is_number",
    "parse_expression",
]

#: Longest expression text accepted; longer text is refused before it is parsed.
MAX_LENGTH = 1000
#: Deepest nesting accepted (``1+1+...+1`` with 100 terms is 100 deep).
MAX_DEPTH = 100
#: Most tree nodes accepted.
MAX_NODES = 500
#: Largest exact power (in bits of numerator or denominator) :meth:`Expression.to_sympy` builds;
#: a larger constant power, such as ``10**10**10``, becomes a float or an error instead.
MAX_EXACT_BITS = 1 << 16

#: Function name -> number of arguments.
FUNCTIONS = {
    "sin": 1,
    "cos": 1,
    "tan": 1,
    "asin": 1,
    "acos": 1,
    "atan": 1,
    "atan2": 2,
    "sinh": 1,
    "cosh": 1,
    "tanh": 1,
    "exp": 1,
    "log": 1,
    "sqrt": 1,
    "abs": 1,
}
_CONSTANTS = {"pi": math.pi, "E": math.e}

#: The whitelist as error messages state it.
ALLOWED = "numbers, + - * / **, parentheses, pi, E, t, " + ", ".join(FUNCTIONS)

_BINARY_OPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_UNARY_OPS = {ast.UAdd: "+", ast.USub: "-"}
# Spelled out so a refusal can say which operator it was.
_REFUSED_OPS = {
    ast.FloorDiv: "//",
    ast.Mod: "%",
    ast.MatMult: "@",
    ast.LShift: "<<",
    ast.RShift: ">>",
    ast.BitOr: "|",
    ast.BitAnd: "&",
    ast.BitXor: "^",
    ast.Not: "not",
    ast.Invert: "~",
}
# What to call a refused node in a message, by ast class name.
_CONSTRUCTS = {
    "Attribute": "attribute access",
    "Subscript": "subscripting",
    "Compare": "comparison",
    "BoolOp": "the boolean operator",
    "Lambda": "lambda",
    "IfExp": "a conditional expression",
    "ListComp": "a comprehension",
    "SetComp": "a comprehension",
    "DictComp": "a comprehension",
    "GeneratorExp": "a comprehension",
    "List": "a list",
    "Tuple": "a tuple",
    "Set": "a set",
    "Dict": "a dict",
    "NamedExpr": "assignment",
    "Starred": "unpacking",
    "JoinedStr": "a string",
    "Await": "await",
    "Yield": "yield",
    "YieldFrom": "yield",
    "Slice": "slicing",
}


# --------------------------------------------------------------------------- tree


@dataclass(frozen=True)
class Number:
    """A numeric literal."""

    value: float


@dataclass(frozen=True)
class Constant:
    """A named constant: ``pi`` or ``E``."""

    name: str

    @property
    def value(self) -> float:
        return _CONSTANTS[self.name]


@dataclass(frozen=True)
class Time:
    """The variable of a tip path: the time ``t``, or the path parameter ``s`` (``name``)."""

    name: str = "t"


@dataclass(frozen=True)
class UnaryOp:
    """``+operand`` or ``-operand``."""

    op: str
    operand: Node


@dataclass(frozen=True)
class BinaryOp:
    """``left op right`` with ``op`` one of ``+ - * / **``."""

    op: str
    left: Node
    right: Node


@dataclass(frozen=True)
class Call:
    """A whitelisted function applied to its arguments."""

    func: str
    args: tuple[Node, ...]


Node = Number | Constant | Time | UnaryOp | BinaryOp | Call


def _children(node: Node) -> tuple[Node, ...]:
    if isinstance(node, UnaryOp):
        return (node.operand,)
    if isinstance(node, BinaryOp):
        return (node.left, node.right)
    if isinstance(node, Call):
        return node.args
    return ()


def _variables(node: Node) -> frozenset[str]:
    """The names of the variables (``t``, ``s``) that appear in ``node``."""
    if isinstance(node, Time):
        return frozenset((node.name,))
    return frozenset().union(*(_variables(c) for c in _children(node)))


def _depends_on_t(node: Node) -> bool:
    return bool(_variables(node))


# --------------------------------------------------------------------------- parsing


class _Refused(Exception):
    """Internal: a node outside the whitelist (turned into an ExpressionError with the path)."""

    def __init__(self, message: str, show_allowed: bool = True):
        super().__init__(message)
        self.show_allowed = show_allowed


class _Converter:
    """ast -> our tree, refusing everything outside the whitelist."""

    def __init__(self, text: str, allow_t: bool, allow_s: bool):
        self.text = text
        self.allowed = {"t": allow_t, "s": allow_s}
        self.nodes = 0

    def _segment(self, node: ast.AST) -> str:
        segment = ast.get_source_segment(self.text, node) or type(node).__name__
        return segment if len(segment) <= 60 else segment[:57] + "..."

    def convert(self, node: ast.AST, depth: int = 0) -> Node:
        self.nodes += 1
        if depth > MAX_DEPTH:
            raise _Refused(
                f"expression is nested too deeply (more than {MAX_DEPTH} levels)",
                show_allowed=False,
            )
        if self.nodes > MAX_NODES:
            raise _Refused(
                f"expression is too long (more than {MAX_NODES} terms)", show_allowed=False
            )
        depth += 1
        if isinstance(node, ast.Constant):
            return self._constant(node)
        if isinstance(node, ast.Name):
            return self._name(node)
        if isinstance(node, ast.BinOp):
            op = type(node.op)
            if op not in _BINARY_OPS:
                raise _Refused(self._refused_operator(op))
            return BinaryOp(
                _BINARY_OPS[op], self.convert(node.left, depth), self.convert(node.right, depth)
            )
        if isinstance(node, ast.UnaryOp):
            op = type(node.op)
            if op not in _UNARY_OPS:
                raise _Refused(self._refused_operator(op))
            return UnaryOp(_UNARY_OPS[op], self.convert(node.operand, depth))
        if isinstance(node, ast.Call):
            return self._call(node, depth)
        kind = _CONSTRUCTS.get(type(node).__name__, type(node).__name__)
        raise _Refused(f"{kind} {self._segment(node)!r} is not allowed in an expression")

    def _refused_operator(self, op: type) -> str:
        symbol = _REFUSED_OPS.get(op, op.__name__)
        return f"the operator {symbol!r} is not allowed in an expression"

    def _constant(self, node: ast.Constant) -> Number:
        value = node.value
        # bool is an int subclass, so it has to be refused before the number test.
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            what = "a string " if isinstance(value, str) else ""
            raise _Refused(f"{what}{self._segment(node)!r} is not allowed in an expression")
        try:
            number = float(value)
        except OverflowError:
            too_large = f"the number {self._segment(node)!r} is too large for a float"
            raise _Refused(too_large, show_allowed=False) from None
        if not math.isfinite(number):
            too_large = f"the number {self._segment(node)!r} is too large for a float"
            raise _Refused(too_large, show_allowed=False)
        return Number(number)

    def _name(self, node: ast.Name) -> Node:
        if node.id in _CONSTANTS:
            return Constant(node.id)
        if node.id in self.allowed:
            if not self.allowed[node.id]:
                raise _Refused(
                    f"{node.id} is not allowed here: {node.id} is only allowed in task.tip "
                    "expressions",
                    show_allowed=False,
                )
            return Time(node.id)
        if node.id in FUNCTIONS:
            raise _Refused(f"{node.id!r} is a function: call it, e.g. {node.id}(...)")
        raise _Refused(f"{node.id!r} is not allowed in an expression")

    def _call(self, node: ast.Call, depth: int) -> Call:
        if not isinstance(node.func, ast.Name):
            if isinstance(node.func, (ast.Attribute, ast.Subscript)):
                self.convert(node.func, depth)  # refuses it, naming the attribute or subscript
            raise _Refused(f"the call {self._segment(node)!r} is not allowed in an expression")
        name = node.func.id
        if name not in FUNCTIONS:
            raise _Refused(f"{name!r} is not allowed in an expression")
        if node.keywords:
            raise _Refused(f"keyword arguments in {self._segment(node)!r} are not allowed")
        arity = FUNCTIONS[name]
        if len(node.args) != arity:
            plural = "argument" if arity == 1 else "arguments"
            raise _Refused(
                f"{name} takes {arity} {plural}, got {len(node.args)} in {self._segment(node)!r}"
            )
        return Call(name, tuple(self.convert(arg, depth) for arg in node.args))


def decimal_digits(value: int) -> int:
    """How many decimal digits ``abs(value)`` has, without writing it out.

    ``str`` refuses integers of more than 4300 digits (and is quadratic in their length).
    """
    value = abs(int(value))
    digits = max(1, int(value.bit_length() * math.log10(2)))
    while value >= 10**digits:
        digits += 1
    while digits > 1 and value < 10 ** (digits - 1):
        digits -= 1
    return digits


def is_number(value: object) -> bool:
    """Whether ``value`` is a real number (int, float, NumPy scalar) and not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def parse_expression(
    text: str | float, *, allow_t: bool, allow_s: bool = False, path: str = ""
) -> Expression:
    """Parse a number or an expression string against the whitelist.

    Parameters
    ----------
    text : str or float
        A Python number (``int`` or ``float``, not ``bool``) or an expression such as
        ``"sqrt(12*50e-12)"`` or ``"2*cos(t)"``.
    allow_t : bool
        Whether the time variable ``t`` may appear (only task tip paths use it).
    allow_s : bool, optional
        Whether the path parameter ``s`` may appear (a tip path in s, docs/problem-file.md);
        one expression never uses both.
    path : str, optional
        Where the expression sits in the problem document; prefixed to every error message.

    Returns
    -------
    Expression

    Raises
    ------
    ExpressionError
        If the text does not parse, uses anything outside the whitelist (or both ``t`` and
        ``s``), is too long or too deeply nested, or is a non-finite number.
    """
    prefix = f"{path}: " if path else ""
    if not is_number(text) and not isinstance(text, str):
        what = "a bool" if isinstance(text, (bool, np.bool_)) else f"a {type(text).__name__}"
        raise ExpressionError(f"{prefix}expected a number or an expression, got {what}")
    if not isinstance(text, str):
        try:
            number = float(text)
        except OverflowError:
            raise ExpressionError(
                f"{prefix}the integer ({decimal_digits(text)} digits) is too large for a float"
            ) from None
        if not math.isfinite(number):
            raise ExpressionError(f"{prefix}{number} is not a finite number")
        # Parsed from its own text, so that -0.5 gives the same tree as "-0.5" and a problem
        # written back out (numbers as text) compares equal to the one read in.
        text = str(int(text)) if isinstance(text, numbers.Integral) else repr(number)

    source = text.strip()
    if not source:
        raise ExpressionError(f"{prefix}empty expression")
    if len(source) > MAX_LENGTH:
        raise ExpressionError(
            f"{prefix}expression is too long ({len(source)} characters, at most {MAX_LENGTH})"
        )
    try:
        module = ast.parse(source, mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError) as error:
        # ValueError: null bytes; RecursionError/MemoryError: pathological nesting.
        reason = getattr(error, "msg", None) or type(error).__name__
        raise ExpressionError(
            f"{prefix}{_quote(source)} is not a valid expression ({reason})"
        ) from None
    try:
        tree = _Converter(source, allow_t, allow_s).convert(module.body)
    except _Refused as refusal:
        allowed = f" (allowed: {ALLOWED})" if refusal.show_allowed else ""
        raise ExpressionError(f"{prefix}{refusal}{allowed}") from None
    variables = _variables(tree)
    if len(variables) > 1:
        # a path in t fixes the timing, a path in s leaves it to the planner: not both
        raise ExpressionError(f"{prefix}uses both t and s")
    return Expression(source, tree, "t" in variables, "s" in variables)


def _quote(source: str, limit: int = 60) -> str:
    """repr of the source, shortened so a 1000-character expression does not flood a message."""
    if len(source) > limit:
        source = source[: limit - 3] + "..."
    return repr(source)


# --------------------------------------------------------------------------- evaluation


def _evaluate(node: Node) -> float:
    """Float value of a t-free tree with :mod:`math` (raises on overflow and domain errors)."""
    if isinstance(node, (Number, Constant)):
        return node.value
    if isinstance(node, UnaryOp):
        value = _evaluate(node.operand)
        return -value if node.op == "-" else value
    if isinstance(node, BinaryOp):
        a, b = _evaluate(node.left), _evaluate(node.right)
        if node.op == "+":
            return a + b
        if node.op == "-":
            return a - b
        if node.op == "*":
            return a * b
        if node.op == "/":
            return a / b
        # math.pow, not **: it raises OverflowError instead of building a huge int, and a
        # negative base with a fractional exponent is a domain error rather than a complex.
        return math.pow(a, b)
    if isinstance(node, Call):
        args = [_evaluate(arg) for arg in node.args]
        if node.func == "abs":
            return abs(args[0])
        return getattr(math, node.func)(*args)
    raise ExpressionError("t has no constant value")


class _Jet:
    """A truncated Taylor series in the variable: ``c[k] = f^(k)(x) / k!`` for k = 0..order.

    ``const`` marks subtrees free of the variable (every coefficient but the first is 0).
    Working with Taylor coefficients rather than derivatives keeps every rule a short
    recurrence (Griewank and Walther, *Evaluating Derivatives*, 2nd ed., ch. 13), the same for
    any order.
    """

    __slots__ = ("c", "const")

    def __init__(self, c, const=False):
        self.c, self.const = list(c), const

    @property
    def f(self):
        return self.c[0]

    @property
    def order(self) -> int:
        return len(self.c) - 1


def _constant_jet(value, order: int) -> _Jet:
    return _Jet([np.float64(value)] + [np.float64(0.0)] * order, True)


def _variable_jet(x: np.ndarray, order: int) -> _Jet:
    return _Jet(([x, np.float64(1.0)] + [np.float64(0.0)] * order)[: order + 1])


def _is_zero(c) -> bool:
    """Whether a coefficient is a scalar 0 (the higher coefficients of ``t`` and of constants):
    products with it are skipped, which keeps a second-order jet as cheap as the hand-written
    second-order rules."""
    if isinstance(c, np.ndarray):
        return c.ndim == 0 and c == 0
    return c == 0  # a NumPy or Python scalar (np.ndim is slow on them, and they are the most)


def _dot(a: list, b: list) -> np.ndarray | float:
    """sum_j a_j b_j, skipping the terms with a scalar 0."""
    total = None
    for x, y in zip(a, b, strict=True):
        if not (_is_zero(x) or _is_zero(y)):
            total = x * y if total is None else total + x * y
    return np.float64(0.0) if total is None else total


def _mul(u: _Jet, v: _Jet) -> _Jet:
    # the Cauchy product, truncated
    return _Jet([_dot(u.c[: k + 1], v.c[k::-1]) for k in range(len(u.c))])


def _div(u: _Jet, v: _Jet) -> _Jet:
    # from u = w v: u_k = sum_j w_j v_(k-j), solved for w_k
    w = []
    for k in range(len(u.c)):
        w.append((u.c[k] - _dot(w, v.c[k:0:-1])) / v.c[0])
    return _Jet(w)


def _compose(u: _Jet, derivatives) -> _Jet:
    """Series of g(u) from g and its derivatives at u_0: sum_k g^(k)(u_0)/k! (u - u_0)^k.

    ``derivatives`` holds g(u_0), g'(u_0), ...; an entry None is a derivative known to be 0
    (a whole power beyond its degree), skipped so that it cannot turn into ``0 * inf``.
    """
    order = u.order
    shift = _Jet([np.float64(0.0)] + u.c[1:])
    out = [derivatives[0]] + [np.float64(0.0)] * order
    power = shift
    for k in range(1, order + 1):
        if derivatives[k] is not None:
            scale = derivatives[k] / math.factorial(k) if k > 1 else derivatives[k]
            # (u - u_0)^k starts at coefficient k
            for j in range(k, order + 1):
                if not _is_zero(power.c[j]):
                    term = scale * power.c[j]
                    out[j] = term if _is_zero(out[j]) else out[j] + term
        if k < order:
            power = _mul(power, shift)
    return _Jet(out)


def _derivative(u: _Jet) -> _Jet:
    """Series of du/dx, one order shorter (padded with a 0 to keep the length)."""
    return _Jet([k * u.c[k] for k in range(1, len(u.c))] + [np.float64(0.0)])


def _integral(value, derivative: _Jet) -> _Jet:
    """The series whose value is ``value`` and whose derivative is ``derivative``."""
    return _Jet([value] + [derivative.c[k - 1] / k for k in range(1, len(derivative.c))])


def _exp(u: _Jet) -> _Jet:
    e = np.exp(u.f)
    return _compose(u, [e] * (u.order + 1))


def _log(u: _Jet) -> _Jet:
    # (log u)^(k) = (-1)^(k-1) (k-1)! / u^k
    derivatives = [np.log(u.f)] + [
        (-1) ** (k - 1) * math.factorial(k - 1) / u.f**k for k in range(1, u.order + 1)
    ]
    return _compose(u, derivatives)


def _power_derivatives(base, c: float, order: int) -> list:
    """d^k/du^k u^c = c (c-1) ... (c-k+1) u^(c-k) at u = base; None past a whole power."""
    out, falling = [], 1.0
    whole = c >= 0 and float(c).is_integer()
    for k in range(order + 1):
        if whole and k > c:
            out.append(None)
            continue
        # u**(c-k) directly, so whole powers stay exact at u = 0
        out.append(falling * np.power(base, c - k))
        falling *= c - k
    return out


def _pow(u: _Jet, v: _Jet) -> _Jet:
    order = u.order
    if v.const:
        c = float(v.f)
        if c == 0:
            return _Jet([np.power(u.f, 0.0)] + [np.float64(0.0)] * order)
        if c == 1:
            return u
        return _compose(u, _power_derivatives(u.f, c, order))
    if u.const and u.f == 0:
        # 0**v(x): zero wherever v > 0; log(0) would turn the derivatives into nan.
        return _Jet([np.power(u.f, v.f)] + [np.float64(0.0)] * order)
    # u**v = exp(v log u): defined for u > 0, which is where a real power with a varying
    # exponent is defined anyway.
    return _exp(_mul(v, _log(u)))


def _sin_cos(u: _Jet, name: str) -> _Jet:
    """sin, cos, sinh or cosh of u."""
    hyperbolic = name.endswith("h")
    s, c = (np.sinh(u.f), np.cosh(u.f)) if hyperbolic else (np.sin(u.f), np.cos(u.f))
    # the derivatives of sin run through sin, cos, -sin, -cos (of sinh through sinh, cosh);
    # those of cos start one step later
    first = 0 if name.startswith("sin") else 1
    derivatives = []
    for k in range(first, first + u.order + 1):
        value = s if k % 2 == 0 else c
        derivatives.append(-value if not hyperbolic and k % 4 >= 2 else value)
    return _compose(u, derivatives)


def _atan2(y: _Jet, x: _Jet) -> _Jet:
    # d atan2(y, x) = (x y' - y x') / (x^2 + y^2)
    numerator = _sub(_mul(x, _derivative(y)), _mul(y, _derivative(x)))
    return _integral(np.arctan2(y.f, x.f), _div(numerator, _add(_mul(x, x), _mul(y, y))))


def _add(u: _Jet, v: _Jet) -> _Jet:
    return _Jet([a + b for a, b in zip(u.c, v.c, strict=True)])


def _sub(u: _Jet, v: _Jet) -> _Jet:
    return _Jet([a - b for a, b in zip(u.c, v.c, strict=True)])


def _function_jet(name: str, u: _Jet) -> _Jet:
    order, f = u.order, u.f
    if name in ("sin", "cos", "sinh", "cosh"):
        return _sin_cos(u, name)
    if name in ("tan", "tanh"):
        hyperbolic = "h" if name == "tanh" else ""
        return _div(_sin_cos(u, "sin" + hyperbolic), _sin_cos(u, "cos" + hyperbolic))
    if name in ("asin", "acos"):
        # asin' = u' (1 - u^2)^(-1/2), acos' = -asin'
        one = _constant_jet(1.0, order)
        root = _pow(_sub(one, _mul(u, u)), _constant_jet(-0.5, order))
        slope = _mul(_derivative(u), root)
        if name == "acos":
            return _integral(np.arccos(f), _Jet([-c for c in slope.c]))
        return _integral(np.arcsin(f), slope)
    if name == "atan":
        return _atan2(u, _constant_jet(1.0, order))
    if name == "exp":
        return _exp(u)
    if name == "log":
        return _log(u)
    if name == "sqrt":
        return _compose(u, _power_derivatives(f, 0.5, order))
    if name == "abs":
        # |u|^(k) = sign(u) u^(k) away from u = 0 (where |u| has no second derivative).
        sign = np.sign(f)
        return _Jet([np.abs(f)] + [sign * c for c in u.c[1:]])
    raise AssertionError(f"no jet rule for {name}")  # FUNCTIONS and this table disagree


def _jet(node: Node, x: np.ndarray, order: int) -> _Jet:
    if isinstance(node, (Number, Constant)):
        return _constant_jet(node.value, order)
    if isinstance(node, Time):
        return _variable_jet(x, order)
    if isinstance(node, UnaryOp):
        u = _jet(node.operand, x, order)
        if node.op == "+":
            return u
        return _Jet([-c for c in u.c], u.const)
    if isinstance(node, BinaryOp):
        u, v = _jet(node.left, x, order), _jet(node.right, x, order)
        if u.const and v.const:
            # Constant subtrees only need their value; skipping the derivative rules keeps
            # e.g. sqrt(0) (infinite slope, but multiplied by zero) from producing nan.
            return _constant_jet(_jet_value(node.op, u.f, v.f), order)
        if node.op == "+":
            return _add(u, v)
        if node.op == "-":
            return _sub(u, v)
        if node.op == "*":
            return _mul(u, v)
        if node.op == "/":
            return _div(u, v)
        return _pow(u, v)
    if isinstance(node, Call):
        args = [_jet(arg, x, order) for arg in node.args]
        if all(a.const for a in args):
            if node.func == "atan2":
                return _constant_jet(np.arctan2(args[0].f, args[1].f), order)
            return _constant_jet(_function_jet(node.func, _constant_jet(args[0].f, 0)).f, order)
        if node.func == "atan2":
            return _atan2(args[0], args[1])
        return _function_jet(node.func, args[0])
    raise AssertionError(f"unknown node {node!r}")


def _jet_value(op: str, a, b):
    if op == "+":
        return a + b
    if op == "-":
        return a - b
    if op == "*":
        return a * b
    if op == "/":
        return a / b
    return np.power(a, b)


# --------------------------------------------------------------------------- Expression


@dataclass(frozen=True)
class Expression:
    """A parsed, whitelisted expression.

    Attributes
    ----------
    source : str
        The text it was parsed from (stripped), used when the problem is written back out.
    tree : Node
        The parsed tree (:class:`Number`, :class:`Constant`, :class:`Time`, :class:`UnaryOp`,
        :class:`BinaryOp`, :class:`Call`).
    depends_on_t : bool
        Whether ``t`` appears in it.
    depends_on_s : bool
        Whether the path parameter ``s`` appears in it (never together with ``t``).
    """

    source: str
    tree: Node = field(repr=False)
    depends_on_t: bool
    depends_on_s: bool = False

    @property
    def variable(self) -> str | None:
        """``"t"`` or ``"s"``, the variable it depends on, or None for a constant."""
        return "t" if self.depends_on_t else "s" if self.depends_on_s else None

    def __str__(self) -> str:
        return self.source

    def value(self) -> float:
        """The value of a constant expression.

        Raises
        ------
        ExpressionError
            If the expression depends on ``t`` or does not evaluate to a finite number
            (overflow, division by zero, a domain error such as ``log(0)``).
        """
        if self.variable is not None:
            raise ExpressionError(
                f"{_quote(self.source)} depends on {self.variable}, so it has no constant value"
            )
        return _constant_value(self.tree, self.source)

    def jet(self, t: ArrayLike, order: int = 2) -> tuple[np.ndarray, ...]:
        """Value and derivatives up to ``order`` with respect to its variable (t or s).

        Parameters
        ----------
        t : array_like
            Values of the variable (times, or path parameters); any shape.
        order : int, optional
            The highest derivative (default 2, what the solver of a path in t needs).

        Returns
        -------
        f, df, d2f, ... : ndarray, each of t's shape
            ``f``, ``f'``, ..., ``f^(order)``; a constant broadcasts to t's shape. Outside the
            domain (``log`` of a negative number, a pole) the entries are ``nan`` or ``inf``;
            no warning is raised, so callers check ``np.isfinite``.
        """
        if not (isinstance(order, int) and order >= 0):
            raise ValueError(f"order must be a whole number >= 0, got {order!r}")
        t = np.asarray(t, dtype=float)
        with np.errstate(all="ignore"):
            coefficients = _jet(self.tree, t, order).c
            jets = []
            for k, c in enumerate(coefficients):
                jet = np.empty(t.shape)  # filled by broadcasting: a constant's single value too
                jet[...] = np.asarray(c, dtype=float) * math.factorial(k)
                jets.append(jet)
            return tuple(jets)

    def to_sympy(self, t_symbol: sympy.Symbol | None = None) -> sympy.Expr:
        """The same expression as a SymPy expression.

        Parameters
        ----------
        t_symbol : sympy.Symbol, optional
            The symbol to use for its variable, ``t`` or ``s`` (default ``Symbol("t")`` or
            ``Symbol("s")``).

        Returns
        -------
        sympy.Expr
            Exact where that is cheap; a constant power whose exact value would exceed
            :data:`MAX_EXACT_BITS` (SymPy would compute it digit by digit) is its float value.

        Raises
        ------
        ExpressionError
            If such a power is not a finite float (``10**10**10``), or depends on t and has an
            exact coefficient that large (``(2*t)**(10**9)``).
        """
        import sympy  # here only: importing SymPy costs more than the whole cached solve path

        if t_symbol is None:
            t_symbol = sympy.Symbol(self.variable or "t")
        return _to_sympy(self.tree, t_symbol, sympy, self.source)


def _constant_value(node: Node, source: str) -> float:
    """:func:`_evaluate`, with every failure an ExpressionError naming ``source``."""
    try:
        result = _evaluate(node)
    except OverflowError:
        reason = "overflow"
    except ZeroDivisionError:
        reason = "division by zero"
    except ValueError:
        reason = "math domain error"
    else:
        if math.isfinite(result):
            return float(result)
        # inf - inf and friends: no exception from math, but no number either.
        raise ExpressionError(f"{_quote(source)} evaluates to {result}, not a finite number")
    raise ExpressionError(f"{_quote(source)} is not a finite number ({reason})")


def _exact_power_is_too_large(base, exponent, sympy) -> bool:
    """Whether SymPy would build a number of more than MAX_EXACT_BITS bits for base**exponent.

    SymPy evaluates a power with a rational exponent exactly when the base is exact (an
    integer, a fraction, a root of one, ...); the result has about ``|exponent|`` times as many
    bits as the largest rational in the base.
    """
    if not isinstance(exponent, sympy.Rational):
        return False  # a float exponent is evaluated in floating point
    rationals = base.atoms(sympy.Rational)
    bits = max((max(abs(r.p).bit_length(), r.q.bit_length()) for r in rationals), default=0)
    return bits * (abs(exponent.p) // exponent.q + 1) > MAX_EXACT_BITS


def _to_sympy(node: Node, t_symbol, sympy, source: str):
    if isinstance(node, Number):
        value = node.value
        if value.is_integer() and abs(value) < 2**53:
            return sympy.Integer(int(value))
        return sympy.Float(value)
    if isinstance(node, Constant):
        return sympy.pi if node.name == "pi" else sympy.E
    if isinstance(node, Time):
        return t_symbol
    if isinstance(node, UnaryOp):
        operand = _to_sympy(node.operand, t_symbol, sympy, source)
        return -operand if node.op == "-" else operand
    if isinstance(node, BinaryOp):
        a = _to_sympy(node.left, t_symbol, sympy, source)
        b = _to_sympy(node.right, t_symbol, sympy, source)
        if node.op == "+":
            return a + b
        if node.op == "-":
            return a - b
        if node.op == "*":
            return a * b
        if node.op == "/":
            return a / b
        if _exact_power_is_too_large(a, b, sympy):
            if _depends_on_t(node.left):
                # e.g. (2*t)**(10**9): SymPy would write out 2**(10**9).
                raise ExpressionError(
                    f"{_quote(source)} has a power too large to build exactly "
                    f"(more than {MAX_EXACT_BITS} bits)"
                )
            return sympy.Float(_constant_value(node, source))
        return sympy.Pow(a, b)
    if isinstance(node, Call):
        args = [_to_sympy(arg, t_symbol, sympy, source) for arg in node.args]
        function = sympy.Abs if node.func == "abs" else getattr(sympy, node.func)
        return function(*args)
    raise AssertionError(f"unknown node {node!r}")

"""The printed statements of a generated function, with the work done twice taken out.

The printer (:mod:`flexbvp.codegen.printer`) writes one statement per intermediate quantity:
the shared expression graph's (``_s``), those of its derivatives (``_d``, ``_h``, ``_b``,
:mod:`flexbvp.codegen.differentiate`) and the common subexpressions of the outputs (``_x``).
Printed separately, they compute some values twice (a second derivative's statements repeat
the first derivative's; ``numpy.cos(_s0)`` is called in every term that has it) and some that
nothing reads (an intermediate of a derivative the outputs do not need). :func:`simplified`,
on the printed source of the statements:

- gives a statement whose right-hand side reads as an earlier one's does (after the renamings
  before it) the earlier one's name, and a statement that only copies a name that name;
- computes a NumPy function called more than once on the same argument once, into a new name
  (``_n0``, ...) just before its first use;
- drops the statements whose names nothing after them reads.

A right-hand side is never rearranged: only names are replaced by names of equal values, and a
call by the name of its value. Every output is therefore computed by the same operations on
the same operands in the same order as before, and the functions return the same numbers to
the bit, in fewer operations (benchmarks/results/search_work.md).
"""

from __future__ import annotations

import re
from collections import Counter

#: ``(target, right-hand side)``, both as printed.
Statement = tuple[str, str]

# the names the printer gives its intermediates (_s0, _d12, _x3, ...): the only names renamed
_TEMPORARY = re.compile(r"\b_[A-Za-z]\w*\b")
_IDENTIFIER = re.compile(r"\b[A-Za-z_]\w*\b")
_CALL = re.compile(r"numpy\.\w+\(")
_HOISTED = "_n"


def simplified(
    statements: list[Statement], outputs: list[Statement]
) -> tuple[list[Statement], list[Statement]]:
    """``statements`` (each target assigned once, in order) and ``outputs`` (entries of the
    output arrays, targets kept) with the repeated and unread work removed (module
    docstring). Statements that assign a name twice are returned unchanged."""
    targets = [target for target, _ in statements]
    if len(set(targets)) != len(targets) or any(t.startswith(_HOISTED) for t in targets):
        return statements, outputs
    statements, outputs = _numbered(statements, outputs)
    statements, outputs = _hoisted(statements, outputs)
    statements, outputs = _numbered(statements, outputs)
    return _live(statements, outputs), outputs


def _renamed(text: str, alias: dict[str, str]) -> str:
    if not alias:
        return text
    return _TEMPORARY.sub(lambda match: alias.get(match.group(0), match.group(0)), text)


def _numbered(
    statements: list[Statement], outputs: list[Statement]
) -> tuple[list[Statement], list[Statement]]:
    """Value numbering on the printed text: a right-hand side seen before, or a bare
    temporary's name, makes the target another name of that value."""
    alias: dict[str, str] = {}
    first: dict[str, str] = {}
    kept: list[Statement] = []
    for target, value in statements:
        value = _renamed(value, alias)
        if _TEMPORARY.fullmatch(value):
            alias[target] = value
        elif value in first:
            alias[target] = first[value]
        else:
            first[value] = target
            kept.append((target, value))
    return kept, [(target, _renamed(value, alias)) for target, value in outputs]


def _innermost_calls(text: str) -> list[str]:
    """The calls ``numpy.f(...)`` in ``text`` whose argument holds no call itself."""
    calls = []
    for match in _CALL.finditer(text):
        depth, start = 1, match.end()
        for end in range(start, len(text)):
            depth += {"(": 1, ")": -1}.get(text[end], 0)
            if depth == 0:
                break
        else:  # unbalanced: not a call this pass understands
            continue
        if not _CALL.search(text, start, end):
            calls.append(text[match.start() : end + 1])
    return calls


def _hoisted(
    statements: list[Statement], outputs: list[Statement]
) -> tuple[list[Statement], list[Statement]]:
    """Every innermost call made more than once, computed once into a new name before the
    first statement that makes it; again on the result, for calls of those names."""
    number = 0
    while True:
        counts = Counter(
            call for _, value in statements + outputs for call in _innermost_calls(value)
        )
        names = {}
        for call, count in counts.items():
            if count > 1:
                names[call] = f"{_HOISTED}{number}"
                number += 1
        if not names:
            return statements, outputs
        pending = dict(names)  # the calls not yet given their statement
        hoisted: list[Statement] = []
        for position, (target, value) in enumerate(statements + outputs):
            for call in [call for call in pending if call in value]:
                hoisted.append((pending.pop(call), call))
            if position < len(statements):
                hoisted.append((target, _calls_named(value, names)))
        statements = hoisted
        outputs = [(target, _calls_named(value, names)) for target, value in outputs]


def _calls_named(value: str, names: dict[str, str]) -> str:
    # the longer calls first, so that no call is cut by a shorter one that it ends with
    for call in sorted(names, key=len, reverse=True):
        value = value.replace(call, names[call])
    return value


def _live(statements: list[Statement], outputs: list[Statement]) -> list[Statement]:
    """The statements some output needs, through the statements after them."""
    needed = {name for _, value in outputs for name in _IDENTIFIER.findall(value)}
    kept = []
    for target, value in reversed(statements):
        if target in needed:
            kept.append((target, value))
            needed.update(_IDENTIFIER.findall(value))
    return kept[::-1]

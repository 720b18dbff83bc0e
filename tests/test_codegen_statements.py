"""The generated functions' statements with the work done twice taken out
(flexbvp.codegen.statements): fewer operations, the same values to the bit.

The reference of every comparison is the printer's output without the pass
(``generate_module(..., simplify=False)``), whose statements compute each value as printed.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
import sympy as sp

from flexbvp import load_example
from flexbvp.codegen.printer import (
    Argument,
    FunctionSpec,
    Output,
    compile_source,
    generate_function,
)
from flexbvp.codegen.statements import simplified
from flexbvp.model.arm import Arm
from flexbvp.model.generated_code import arm_module_source
from flexbvp.ocp.generated_code import ocp_module_source


def _calls(source: str, function: str) -> int:
    return len(re.findall(rf"numpy\.{function}\(", source))


def test_a_repeated_call_is_made_once_and_a_repeated_statement_is_a_name():
    statements = [
        ("_s0", "(a + b)"),
        ("_d1", "1"),
        ("_d2", "(L*_d1*numpy.cos(_s0))"),
        ("_h1", "1"),
        ("_h2", "(L*_h1*numpy.cos(_s0))"),  # _d2 again, through _h1 = _d1
        ("_h3", "_s0"),  # a copy
        ("_h4", "(_h3*numpy.sin(_s0))"),
        ("_h5", "(numpy.sin(_s0)*numpy.cos(_s0))"),
        ("_dead", "(numpy.cos(_s0)**2)"),  # read by nothing
    ]
    outputs = [("y[0]", "(_d2 + _h2)"), ("y[1]", "(_h4 + _h5)")]
    kept, entries = simplified(statements, outputs)
    source = "\n".join(f"{t} = {v}" for t, v in kept + entries)
    assert _calls(source, "cos") == 1 and _calls(source, "sin") == 1
    assert [t for t, _ in kept if t in ("_h1", "_h2", "_h3", "_dead")] == []
    assert entries[0] == ("y[0]", "(_d2 + _d2)")
    # the same operations in the same order: a right-hand side only had names replaced
    assert "(_s0*_n" in dict(kept)["_h4"]
    arguments = {"numpy": np, "a": np.array([0.3, -1.2]), "b": np.array([0.7, 2.5]), "L": 1.7}
    results = []
    for lines, entries_of in ((statements, outputs), (kept, entries)):
        namespace = dict(arguments)
        exec("\n".join(f"{t} = {v}" for t, v in lines), namespace)  # noqa: S102
        results.append([eval(v, namespace) for _, v in entries_of])  # noqa: S307
    for got, expected in zip(results[1], results[0], strict=True):
        np.testing.assert_array_equal(got, expected)


def test_statements_assigning_a_name_twice_are_left_as_they_are():
    statements = [("_s0", "numpy.cos(a)"), ("_s0", "numpy.cos(a)")]
    assert simplified(statements, [("y[0]", "_s0")]) == (statements, [("y[0]", "_s0")])


def _outputs(function, arguments):
    values = function(*arguments)
    return values if isinstance(values, tuple) else (values,)


def _compare(source, reference, rng, points=(None, 1, 33)):
    """Every function of ``source`` against ``reference``'s, to the bit, at random arguments:
    one point (the arguments' columns, as integrators call them), one column, many columns."""
    simplified_ns, reference_ns = compile_source(source), compile_source(reference)
    names = re.findall(r"^def (\w+)\(", reference, re.MULTILINE)
    for name in names:
        signature = re.search(rf"^def {name}\((.*)\):$", reference, re.MULTILINE).group(1)
        arguments = [a.strip() for a in signature.split(",")]
        sizes = {
            a: len(re.search(rf"^    (.*), = {a}$", reference, re.MULTILINE).group(1).split(","))
            for a in arguments
        }
        for m in points:
            values = [
                rng.uniform(0.5, 2.0, sizes[a])
                if a == "p" or m is None
                else rng.uniform(-2.0, 2.0, (sizes[a], m))
                for a in arguments
            ]
            got = _outputs(simplified_ns[name], values)
            expected = _outputs(reference_ns[name], values)
            for g, e in zip(got, expected, strict=True):
                np.testing.assert_array_equal(np.asarray(g), np.asarray(e), err_msg=name)
    return names


def test_a_function_with_assignments_gives_the_printers_values_to_the_bit():
    # assignments as the derivatives' graphs give them: one quantity twice under two names,
    # a sine in several, one that no output reads
    x0, x1, p0 = sp.symbols("x0 x1 p0", real=True)
    s0, d1, h1, b1, unused = sp.symbols("_s0 _d1 _h1 _b1 _u1")
    spec = FunctionSpec(
        "f",
        (Argument("x", (x0, x1)), Argument("p", (p0,))),
        (Output("value", [d1 * x1 + h1, b1 * sp.cos(s0)]),),
        assignments=(
            (s0, x0 + x1),
            (d1, p0 * sp.sin(s0)),
            (h1, p0 * sp.sin(s0)),
            (b1, sp.sin(s0) * x0),
            (unused, sp.cos(s0) ** 2),
        ),
    )
    source = generate_function(spec)
    reference = generate_function(spec, simplify=False)
    assert _calls(source, "sin") == 1 < _calls(reference, "sin")
    assert "_u1" not in source and "_h1" not in source
    _compare("import numpy\n" + source, "import numpy\n" + reference, np.random.default_rng(3))


@pytest.fixture(scope="module")
def paper_structure():
    return Arm(load_example("paper-deflection").robot).structure


def test_the_paper_arms_modules_give_the_printers_values_to_the_bit(paper_structure):
    rng = np.random.default_rng(0)
    arm = arm_module_source(paper_structure)
    arm_reference = arm_module_source(paper_structure, simplify=False)
    assert _compare(arm, arm_reference, rng) == ["dynamics", "kinematics", "energy"]
    ocp = ocp_module_source(paper_structure, ("x",), "rigid")
    ocp_reference = ocp_module_source(paper_structure, ("x",), "rigid", simplify=False)
    assert _compare(ocp, ocp_reference, rng) == ["constraint", "gradient", "hessian"]
    # the Hessian's statements repeated the first derivatives' and their sines and cosines
    lines = [line for line in ocp.split("def hessian")[1].splitlines() if " = " in line]
    reference_lines = [
        line for line in ocp_reference.split("def hessian")[1].splitlines() if " = " in line
    ]
    assert len(lines) < 0.85 * len(reference_lines)
    hessian = ocp.split("def hessian")[1]
    assert _calls(hessian, "cos") + _calls(hessian, "sin") <= 6

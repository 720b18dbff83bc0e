"""The arm's generated module: what it contains, and where its cached copy comes from.

SymPy is imported lazily, inside :func:`arm_module_source`, so that a cache hit costs nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ..codegen.cache import load_or_generate

_HERE = Path(__file__).resolve().parent
_CODEGEN = _HERE.parent / "codegen"
#: The source files whose output is the arm module: editing one makes every cached copy stale.
ARM_CODE_SOURCES = (
    _HERE / "lagrangian.py",
    _HERE / "structure.py",
    _HERE / "generated_code.py",
    _CODEGEN / "printer.py",
    _CODEGEN / "statements.py",
    _CODEGEN / "differentiate.py",
    _CODEGEN / "cache.py",
)


def arm_module(structure, progress: Callable[[str], None] | None = None):
    """``(module, cache_hit)``: the arm's generated functions for ``structure``."""
    return load_or_generate(
        "arm",
        structure.to_json(),
        lambda: arm_module_source(structure),
        progress,
        sources=ARM_CODE_SOURCES,
    )


def arm_module_source(structure, *, cse: bool = True, simplify: bool = True) -> str:
    """Source of the arm's generated module.

    Functions (``q, qd`` of shape ``(nq, ...)``, ``p`` the parameter vector):

    - ``dynamics(q, qd, p) -> M (nq, nq, ...), d (nq, ...)``
    - ``kinematics(q, qd, p) -> tip_rigid (2, ...), tip_elastic (2, ...),
      jacobian_rigid (2, nq, ...), jacobian_elastic (2, nq, ...),
      jdot_qd_rigid (2, ...), jdot_qd_elastic (2, ...)``
    - ``energy(q, qd, p) -> kinetic (1, ...), potential (1, ...)``
    """
    import sympy as sp

    from ..codegen.printer import Argument, FunctionSpec, Output, generate_module
    from .lagrangian import derive_arm

    arm = derive_arm(structure)
    q, qd = sp.Matrix(arm.q), sp.Matrix(arm.qd)
    arguments = (Argument("q", arm.q), Argument("qd", arm.qd), Argument("p", arm.params))
    kinematic_outputs = []
    for label, tip in (("rigid", arm.tip_rigid), ("elastic", arm.tip_elastic)):
        jacobian = tip.jacobian(q)
        jdot_qd = (jacobian * qd).jacobian(q) * qd
        kinematic_outputs += [(label, tip, jacobian, jdot_qd)]
    specs = [
        FunctionSpec(
            "dynamics",
            arguments,
            (Output("M", arm.mass_matrix), Output("d", list(arm.forcing))),
            "M(q) and d(q, qd) of eqs. (1)-(2).",
        ),
        FunctionSpec(
            "kinematics",
            arguments,
            tuple(
                output
                for label, tip, jacobian, jdot_qd in kinematic_outputs
                for output in (
                    Output(f"tip_{label}", list(tip)),
                    Output(f"jacobian_{label}", jacobian),
                    Output(f"jdot_qd_{label}", list(jdot_qd)),
                )
            ),
            "Tip positions, their Jacobians in q and Jdot qd "
            "(rigid: eq. 6; elastic: deflected tip).",
        ),
        FunctionSpec(
            "energy",
            arguments,
            (Output("kinetic", [arm.kinetic]), Output("potential", [arm.potential])),
            "Kinetic and potential energy.",
        ),
    ]
    return generate_module(specs, cse=cse, simplify=simplify)

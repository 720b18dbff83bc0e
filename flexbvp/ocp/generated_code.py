"""The optimal-control module: the generated necessary conditions of a problem's shape.

SymPy is imported lazily, inside :func:`ocp_module_source`, so that a cache hit costs nothing.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from ..codegen.cache import load_or_generate
from ..model.generated_code import ARM_CODE_SOURCES

_HERE = Path(__file__).resolve().parent
#: The source files whose output is the optimal-control module (the arm's derivation included).
OCP_CODE_SOURCES = (*ARM_CODE_SOURCES, _HERE / "conditions.py", _HERE / "generated_code.py")


def ocp_module(
    structure,
    coordinates: Sequence[str],
    tip_point: str,
    progress: Callable[[str], None] | None = None,
):
    """The generated module of the necessary conditions for an arm and a task's shape."""
    recipe = f"{structure.to_json()}|task={','.join(coordinates)}|tip_point={tip_point}"
    say = progress or (lambda message: None)

    def generate() -> str:
        say(
            f"ocp code: deriving the necessary conditions of {4 * structure.num_coordinates} "
            f"components and generating their code; expect {_expected_time(structure)}"
        )
        return ocp_module_source(structure, coordinates, tip_point)

    module, _ = load_or_generate("ocp", recipe, generate, progress, sources=OCP_CODE_SOURCES)
    return module


def limits_module(structure, progress: Callable[[str], None] | None = None):
    """The generated module of the torque limits' costate terms for an arm
    (``flexbvp.ocp.conditions.torque_function_specs``) and of the arm's terms the limited
    torques are formed from, in long double (:func:`extended_terms_specs`); its own cache
    entry, so that a problem without limits never derives it and the optimal-control module
    stays what it was."""

    def generate() -> str:
        from ..codegen.printer import generate_module
        from .conditions import torque_function_specs

        return generate_module(
            [*torque_function_specs(structure), *extended_terms_specs(structure)]
        )

    module, _ = load_or_generate(
        "limits", structure.to_json(), generate, progress, sources=OCP_CODE_SOURCES
    )
    return module


def extended_terms_specs(structure) -> list:
    """Two functions computed in long double (:class:`flexbvp.codegen.printer.FunctionSpec`,
    ``extended``): ``extended_dynamics(q, qd, p) -> M (nq, nq), d (nq)`` (eqs. (1)-(2)) and,
    per tip point, ``extended_kinematics_<tip>(q, qd, p) -> jacobian (2, nq), jdot_qd (2)``,
    from which the reduced system ``E qdd + e`` of any task (``flexbvp.ocp.conditions``) and
    the joint torques ``M_1 qdd + d_1`` are assembled.

    A torque limit's barrier takes the gap between the bound and the torque at ``u = 0``, a
    difference of terms much larger than the torque where the limit binds (docs/solver.md,
    "The elbow's torque"); in double precision their rounding sets a floor on the multiplier's
    accuracy that grows like ``1 / eps``. Only that gap is formed from these terms
    (``flexbvp.ocp.limits``); the Jacobians stay double."""
    import sympy as sp

    from ..codegen.printer import Argument, FunctionSpec, Output
    from ..model.lagrangian import derive_arm

    arm = derive_arm(structure)
    q, qd = sp.Matrix(arm.q), sp.Matrix(arm.qd)
    arguments = (Argument("q", arm.q), Argument("qd", arm.qd), Argument("p", arm.params))
    specs = [
        FunctionSpec(
            "extended_dynamics",
            arguments,
            (Output("M", arm.mass_matrix), Output("d", list(arm.forcing))),
            "M(q) and d(q, qd) of eqs. (1)-(2), in long double.",
            extended=True,
        )
    ]
    for label, tip in (("rigid", arm.tip_rigid), ("elastic", arm.tip_elastic)):
        jacobian = tip.jacobian(q)
        jdot_qd = (jacobian * qd).jacobian(q) * qd
        specs.append(
            FunctionSpec(
                f"extended_kinematics_{label}",
                arguments,
                (Output("jacobian", jacobian), Output("jdot_qd", list(jdot_qd))),
                f"The {label} tip's Jacobian and Jdot qd, in long double.",
                extended=True,
            )
        )
    return specs


def _expected_time(structure) -> str:
    """A rough duration for a cold derivation (benchmarks/results/scaling.md: two links of two
    modes take a fraction of a second, three links of three modes seconds, five links of four
    modes about two minutes)."""
    coordinates = structure.num_coordinates
    if coordinates <= 5:
        return "a few seconds"
    if coordinates <= 12:
        return "up to a minute"
    return "one to a few minutes (it is cached afterwards)"


def ocp_module_source(
    structure, coordinates, tip_point, *, cse: bool = True, simplify: bool = True
) -> str:
    """Source of the optimal-control module (see ``flexbvp.ocp.conditions``)."""
    from ..codegen.printer import generate_module
    from .conditions import ocp_function_specs

    specs = ocp_function_specs(structure, coordinates, tip_point)
    source = generate_module(specs, cse=cse, simplify=simplify)
    # the task's shape, for code that assembles the same system from the arm's terms (the
    # torque limits' long-double gap, flexbvp.ocp.limits)
    return source + (f"\n\nTASK_COORDINATES = {tuple(coordinates)!r}\nTIP_POINT = {tip_point!r}\n")

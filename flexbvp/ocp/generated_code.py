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
    (``flexbvp.ocp.conditions.torque_function_specs``); its own cache entry, so that a problem
    without limits never derives it and the optimal-control module stays what it was."""

    def generate() -> str:
        from ..codegen.printer import generate_module
        from .conditions import torque_function_specs

        return generate_module(torque_function_specs(structure))

    module, _ = load_or_generate(
        "limits", structure.to_json(), generate, progress, sources=OCP_CODE_SOURCES
    )
    return module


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
    return generate_module(specs, cse=cse, simplify=simplify)

"""The shape of an arm, apart from its numbers, and the parameter vector that carries the numbers.

The symbolic derivation depends only on *structure*: how many links, which are flexible with how
many elastic coordinates, which modal matrices are diagonal, and which optional effects (gravity,
payload, damping) are present. Lengths, masses and modal integrals enter the generated code as
entries of one parameter vector ``p``. So one derivation serves every arm of the same structure
(a sweep over stiffness, a continuation in it) and the cache key is a hash of the structure alone.

NumPy only: this module runs on the cached path.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from .links import LinkProperties

# An off-diagonal modal-matrix entry below this fraction of the diagonal is an exact zero that
# rounding made nonzero (clamped-free modes are orthogonal); treating it as structural zero
# keeps the symbolic expressions small.
_ZERO_RELATIVE = 1e-12
#: Parameter-name prefixes of a stiffened link's foreshortening matrices (docs/model.md):
#: ``G`` for the end's shortening, ``H`` and ``J`` for the kinetic energy.
FORESHORTENING_LABELS = ("G", "H", "J")


@dataclass(frozen=True)
class LinkStructure:
    flexible: bool
    num_elastic: int
    mass_pattern: tuple[tuple[bool, ...], ...]  # True where the modal mass entry is nonzero
    stiffness_pattern: tuple[tuple[bool, ...], ...]
    damping_pattern: tuple[tuple[bool, ...], ...]
    joint_damping: bool
    # the foreshortening matrices G, H, J of a stiffened link share one pattern
    geometric_stiffening: bool = False
    foreshortening_pattern: tuple[tuple[bool, ...], ...] = ()


@dataclass(frozen=True)
class ArmStructure:
    """Everything the derivation depends on; nothing it does not.

    ``parameter_names`` lists the entries of the parameter vector in order; the symbolic
    derivation creates one symbol per name and :func:`parameter_vector` fills the numbers in the
    same order.
    """

    links: tuple[LinkStructure, ...]
    gravity: bool
    payload: bool

    @property
    def num_joints(self) -> int:
        return len(self.links)

    @property
    def num_elastic(self) -> int:
        return sum(link.num_elastic for link in self.links)

    @property
    def num_coordinates(self) -> int:
        return self.num_joints + self.num_elastic

    def elastic_slices(self) -> list[slice]:
        """Where each link's elastic coordinates sit in ``Phi`` (empty slices for rigid links)."""
        slices, start = [], 0
        for link in self.links:
            slices.append(slice(start, start + link.num_elastic))
            start += link.num_elastic
        return slices

    @property
    def parameter_names(self) -> tuple[str, ...]:
        names = []
        for i, link in enumerate(self.links, start=1):
            names += [f"L_{i}", f"m_{i}", f"S_{i}", f"I_{i}"]
            if link.joint_damping:
                names.append(f"c_{i}")
            for k in range(link.num_elastic):
                names += [f"a_{i}_{k}", f"b_{i}_{k}", f"e_{i}_{k}", f"s_{i}_{k}"]
            for label, pattern in (
                ("M", link.mass_pattern),
                ("K", link.stiffness_pattern),
                ("D", link.damping_pattern),
            ):
                for row, column in _upper_entries(pattern):
                    names.append(f"{label}_{i}_{row}_{column}")
            if link.geometric_stiffening:
                for label in FORESHORTENING_LABELS:
                    for row, column in _upper_entries(link.foreshortening_pattern):
                        names.append(f"{label}_{i}_{row}_{column}")
        if self.payload:
            names += ["m_p", "J_p"]
        if self.gravity:
            names.append("g")
        return tuple(names)

    def to_json(self) -> str:
        """A canonical text of the structure, the input of the cache key."""
        return json.dumps(
            {
                "links": [
                    {
                        "flexible": link.flexible,
                        "num_elastic": link.num_elastic,
                        "mass_pattern": link.mass_pattern,
                        "stiffness_pattern": link.stiffness_pattern,
                        "damping_pattern": link.damping_pattern,
                        "joint_damping": link.joint_damping,
                        "geometric_stiffening": link.geometric_stiffening,
                        "foreshortening_pattern": link.foreshortening_pattern,
                    }
                    for link in self.links
                ],
                "gravity": self.gravity,
                "payload": self.payload,
            },
            sort_keys=True,
        )


def _upper_entries(pattern):
    size = len(pattern)
    return [
        (row, column) for row in range(size) for column in range(row, size) if pattern[row][column]
    ]


def _pattern(matrix: np.ndarray) -> tuple[tuple[bool, ...], ...]:
    if matrix.size == 0:
        return ()
    reference = (
        np.max(np.abs(np.diag(matrix))) if np.any(np.diag(matrix)) else np.max(np.abs(matrix))
    )
    if reference == 0.0:
        return tuple(tuple(False for _ in row) for row in matrix)
    nonzero = np.abs(matrix) > _ZERO_RELATIVE * reference
    nonzero = nonzero | nonzero.T
    return tuple(tuple(bool(v) for v in row) for row in nonzero)


def _foreshortening_pattern(p: LinkProperties) -> tuple[tuple[bool, ...], ...]:
    if not p.geometric_stiffening:
        return ()
    union = np.abs(p.foreshortening) / np.max(np.abs(p.foreshortening))
    for matrix in (p.foreshortening_mass, p.foreshortening_moment):
        union = np.maximum(union, np.abs(matrix) / np.max(np.abs(matrix)))
    return _pattern(union)


def arm_structure(
    properties: list[LinkProperties], gravity: float, payload_mass: float, payload_inertia: float
) -> ArmStructure:
    links = tuple(
        LinkStructure(
            flexible=p.flexible,
            num_elastic=p.num_elastic,
            mass_pattern=_pattern(p.modal_mass),
            stiffness_pattern=_pattern(p.modal_stiffness),
            damping_pattern=_pattern(p.modal_damping),
            joint_damping=p.joint_damping != 0.0,
            geometric_stiffening=p.geometric_stiffening,
            foreshortening_pattern=_foreshortening_pattern(p),
        )
        for p in properties
    )
    return ArmStructure(
        links=links, gravity=gravity != 0.0, payload=(payload_mass != 0.0 or payload_inertia != 0.0)
    )


def parameter_vector(
    structure: ArmStructure,
    properties: list[LinkProperties],
    gravity: float,
    payload_mass: float,
    payload_inertia: float,
) -> np.ndarray:
    """The numbers of an arm, in the order of ``structure.parameter_names``."""
    values = []
    for link, p in zip(structure.links, properties, strict=True):
        values += [p.length, p.mass, p.first_moment, p.inertia]
        if link.joint_damping:
            values.append(p.joint_damping)
        for k in range(link.num_elastic):
            values += [p.shape_integral[k], p.moment_integral[k], p.tip_value[k], p.tip_slope[k]]
        for pattern, matrix in (
            (link.mass_pattern, p.modal_mass),
            (link.stiffness_pattern, p.modal_stiffness),
            (link.damping_pattern, p.modal_damping),
        ):
            for row, column in _upper_entries(pattern):
                values.append(matrix[row, column])
        if link.geometric_stiffening:
            # in the order of FORESHORTENING_LABELS
            for matrix in (p.foreshortening, p.foreshortening_mass, p.foreshortening_moment):
                for row, column in _upper_entries(link.foreshortening_pattern):
                    values.append(matrix[row, column])
    if structure.payload:
        values += [payload_mass, payload_inertia]
    if structure.gravity:
        values.append(gravity)
    vector = np.array(values, dtype=float)
    assert vector.size == len(structure.parameter_names)
    return vector

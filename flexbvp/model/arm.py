"""A configured arm: modal data, structure, parameter vector and its generated functions.

This is the numeric face of the model. Building one derives and generates code only on a cache
miss; on a hit it imports the cached module and never touches SymPy.
"""

from __future__ import annotations

import json
from collections.abc import Callable

import numpy as np

from .generated_code import arm_module
from .links import LinkProperties, link_properties
from .structure import ArmStructure, arm_structure, parameter_vector


class Arm:
    """A planar chain of rigid and flexible links with generated, vectorised dynamics.

    Parameters
    ----------
    robot : flexbvp.config.Robot
        Anything with ``links`` (each with the ``flexbvp.config.Link`` fields), ``gravity`` and
        ``payload.mass`` / ``payload.inertia``.
    progress : callable, optional
        Receives one-line progress messages (cache hit, derivation).

    Notes
    -----
    Coordinates are ``q = [theta_1..n, Phi_1..r]`` (elastic coordinates link by link). Every
    evaluation method takes ``q, qd`` of shape ``(nq,)`` or ``(nq, m)`` and returns arrays whose
    trailing axes are those of the points.
    """

    def __init__(self, robot, progress: Callable[[str], None] | None = None):
        self.robot = robot
        self.properties: list[LinkProperties] = [link_properties(link) for link in robot.links]
        payload = robot.payload
        self.structure: ArmStructure = arm_structure(
            self.properties, robot.gravity, payload.mass, payload.inertia
        )
        self.params = parameter_vector(
            self.structure, self.properties, robot.gravity, payload.mass, payload.inertia
        )
        self.progress = progress
        self.module, self.cache_hit = arm_module(self.structure, progress)

    # dimensions -----------------------------------------------------------------------------
    @property
    def num_joints(self) -> int:
        return self.structure.num_joints

    @property
    def num_elastic(self) -> int:
        return self.structure.num_elastic

    @property
    def num_coordinates(self) -> int:
        return self.structure.num_coordinates

    def elastic_slices(self) -> list[slice]:
        return self.structure.elastic_slices()

    # evaluation -----------------------------------------------------------------------------
    def dynamics(self, q, qd):
        """``M(q)`` shape (nq, nq, ...) and ``d(q, qd)`` shape (nq, ...) of eqs. (1)-(2)."""
        return self.module.dynamics(q, qd, self.params)

    def partitioned(self, q, qd) -> dict:
        """The blocks of eqs. (1)-(2): ``M11`` (n, n, ...), ``M12`` (n, r, ...),
        ``M22`` (r, r, ...), ``d1`` (n, ...) and ``d2`` (r, ...)."""
        mass, forcing = self.dynamics(q, qd)
        n = self.num_joints
        return {
            "M11": mass[:n, :n],
            "M12": mass[:n, n:],
            "M22": mass[n:, n:],
            "d1": forcing[:n],
            "d2": forcing[n:],
        }

    def mass_matrix(self, q):
        return self.dynamics(q, np.zeros_like(np.asarray(q, dtype=float)))[0]

    def kinematics(self, q, qd=None) -> dict:
        """Tip positions (2, ...), Jacobians (2, nq, ...) and ``Jdot qd`` (2, ...), rigid and
        elastic."""
        q = np.asarray(q, dtype=float)
        qd = np.zeros_like(q) if qd is None else qd
        names = (
            "tip_rigid",
            "jacobian_rigid",
            "jdot_qd_rigid",
            "tip_elastic",
            "jacobian_elastic",
            "jdot_qd_elastic",
        )
        return dict(zip(names, self.module.kinematics(q, qd, self.params), strict=True))

    def energy(self, q, qd):
        """Kinetic and potential energy, each of shape (...)."""
        kinetic, potential = self.module.energy(q, qd, self.params)
        return kinetic[0], potential[0]

    def torques(self, q, qd, qdd):
        """Joint torques from eq. (1): ``tau = M11 thdd + M12 Phidd + d1``, shape (n, ...)."""
        mass, forcing = self.dynamics(q, qd)
        qdd = np.asarray(qdd, dtype=float)
        generalised = np.einsum("ij...,j...->i...", mass, qdd) + forcing
        return generalised[: self.num_joints]

    @property
    def flexible_links(self) -> tuple[int, ...]:
        """0-based indices of the flexible links, base to tip."""
        return tuple(i for i, props in enumerate(self.properties) if props.flexible)

    def tip_deflection_rows(self) -> np.ndarray:
        """``W`` of shape (f, r): ``W @ Phi`` are the flexible links' tip deflections
        ``w_i(L_i)`` (m, transverse to each link's rigid axis; docs/model.md), one row per
        flexible link, base to tip (``limits.tip_deflection``' order)."""
        slices = self.elastic_slices()
        rows = np.zeros((len(self.flexible_links), self.num_elastic))
        flexible = 0
        for props, elastic in zip(self.properties, slices, strict=True):
            if props.flexible:
                rows[flexible, elastic] = props.tip_value
                flexible += 1
        return rows

    def summary(self) -> dict:
        """The model as ``flexbvp inspect`` reports it."""
        links = []
        for index, (link, props) in enumerate(
            zip(self.robot.links, self.properties, strict=True), start=1
        ):
            entry = {
                "index": index,
                "flexible": bool(props.flexible),
                "length": props.length,
                "mass": props.mass,
            }
            if props.flexible:
                entry["elastic_coordinates"] = props.num_elastic
                entry["discretization"] = link.discretization
                entry["natural_frequencies"] = [float(w) for w in props.natural_frequencies]
            links.append(entry)
        return {
            "joints": self.num_joints,
            "elastic_coordinates": self.num_elastic,
            "links": links,
            "structure": json.loads(self.structure.to_json()),
        }

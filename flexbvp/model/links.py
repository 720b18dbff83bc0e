"""Links as the dynamics sees them: the modal-integral interface.

Whatever the discretisation of a flexible link (clamped-free assumed modes, or modes of a
Hermite-cubic finite-element beam), the Lagrangian needs only a handful of integrals over the
link and the values of the shape functions at its tip. ``LinkProperties`` carries exactly those,
so the symbolic derivation never sees how they were obtained.

Conventions (docs/model.md): the link's own frame has its x axis along the undeformed link, origin
at the driving joint; the transverse deflection is ``w(xi, t) = sum_k phi_k(xi) Phi_k(t)``; mode
shapes are normalised so that ``phi_k(L) = 1``, so ``Phi_k`` are in metres and their sum is the
tip deflection.

NumPy only: this module runs on the cached path, where SymPy is never imported.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..cantilever import cantilever_roots

# Gauss-Legendre points per element (FE) or for the whole link (assumed modes). 64 points
# integrate the products of clamped-free modes 1..10 (beta L < 32) to machine precision.
_GAUSS_POINTS_MODES = 64
# A cubic times a cubic times xi is degree 7: four Gauss points are exact, five leave margin.
_GAUSS_POINTS_PER_ELEMENT = 5


@dataclass(frozen=True)
class ShapeBasis:
    """Shape functions of one flexible link and how to integrate over it.

    Attributes
    ----------
    values, slopes, curvatures : callable
        ``f(xi) -> ndarray, shape (r, len(xi))``: ``phi_k``, ``phi_k'``, ``phi_k''``.
    nodes, weights : ndarray, shape (g,)
        A quadrature rule on ``[0, L]`` exact (to rounding) for the products the link needs.
    """

    values: Callable
    slopes: Callable
    curvatures: Callable
    nodes: np.ndarray
    weights: np.ndarray


@functools.cache
def _legendre(points: int) -> tuple[np.ndarray, np.ndarray]:
    # an eigenvalue problem of size `points`: computed once, not for every link of every point
    return np.polynomial.legendre.leggauss(points)


def _gauss(a: float, b: float, points: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = _legendre(points)
    half = 0.5 * (b - a)
    return a + half * (x + 1.0), half * w


def assumed_mode_basis(length: float, modes: int) -> ShapeBasis:
    """Clamped-free Euler-Bernoulli eigenfunctions, normalised to ``phi_k(L) = 1``.

    ``phi = cosh(b xi) - cos(b xi) - sigma (sinh(b xi) - sin(b xi))`` is evaluated as
    ``((1 - sigma) e^{z} + (1 + sigma) e^{-z}) / 2 - cos z + sigma sin z`` with ``1 - sigma``
    formed without cancellation, so higher modes keep full accuracy.
    """
    beta_l = cantilever_roots(modes)
    beta = beta_l / length
    # sigma = (cosh x + cos x) / (sinh x + sin x);
    # 1 - sigma = (sin x - cos x - e^-x) / (sinh x + sin x)
    denominator = np.sinh(beta_l) + np.sin(beta_l)
    one_minus_sigma = (np.sin(beta_l) - np.cos(beta_l) - np.exp(-beta_l)) / denominator
    sigma = 1.0 - one_minus_sigma

    def raw(xi: np.ndarray, derivative: int) -> np.ndarray:
        z = np.multiply.outer(beta, np.atleast_1d(np.asarray(xi, dtype=float)))
        s = sigma[:, None]
        oms = one_minus_sigma[:, None]
        grow = 0.5 * np.exp(z)
        # cosh z - sigma sinh z and its derivatives, written with e^{+z}, e^{-z}
        if derivative % 2 == 0:
            hyperbolic = oms * grow + 0.5 * (1.0 + s) * np.exp(-z)
        else:
            hyperbolic = oms * grow - 0.5 * (1.0 + s) * np.exp(-z)
        trig = {
            0: -np.cos(z) + s * np.sin(z),
            1: np.sin(z) + s * np.cos(z),
            2: np.cos(z) - s * np.sin(z),
        }[derivative]
        return (beta[:, None] ** derivative) * (hyperbolic + trig)

    tip = raw(np.array([length]), 0)[:, 0]

    def values(xi):
        return raw(xi, 0) / tip[:, None]

    def slopes(xi):
        return raw(xi, 1) / tip[:, None]

    def curvatures(xi):
        return raw(xi, 2) / tip[:, None]

    nodes, weights = _gauss(0.0, length, _GAUSS_POINTS_MODES)
    return ShapeBasis(values, slopes, curvatures, nodes, weights)


def hermite_element_matrices(h: float) -> tuple[np.ndarray, np.ndarray]:
    """Consistent mass (per unit mass per length) and stiffness (per unit EI) of one element.

    Degrees of freedom ``[w_0, w_0', w_1, w_1']``.
    """
    mass = (h / 420.0) * np.array(
        [
            [156.0, 22 * h, 54.0, -13 * h],
            [22 * h, 4 * h * h, 13 * h, -3 * h * h],
            [54.0, 13 * h, 156.0, -22 * h],
            [-13 * h, -3 * h * h, -22 * h, 4 * h * h],
        ]
    )
    stiffness = (1.0 / h**3) * np.array(
        [
            [12.0, 6 * h, -12.0, 6 * h],
            [6 * h, 4 * h * h, -6 * h, 2 * h * h],
            [-12.0, -6 * h, 12.0, -6 * h],
            [6 * h, 2 * h * h, -6 * h, 4 * h * h],
        ]
    )
    return mass, stiffness


def _hermite_global(length: float, elements: int, xi: np.ndarray, derivative: int) -> np.ndarray:
    """Global Hermite basis (clamped node removed) at ``xi``: shape (2 N, len(xi))."""
    xi = np.atleast_1d(np.asarray(xi, dtype=float))
    h = length / elements
    element = np.clip((xi // h).astype(int), 0, elements - 1)
    s = (xi - element * h) / h
    if derivative == 0:
        local = np.array(
            [
                1 - 3 * s**2 + 2 * s**3,
                h * (s - 2 * s**2 + s**3),
                3 * s**2 - 2 * s**3,
                h * (-(s**2) + s**3),
            ]
        )
    elif derivative == 1:
        local = np.array(
            [
                (-6 * s + 6 * s**2) / h,
                1 - 4 * s + 3 * s**2,
                (6 * s - 6 * s**2) / h,
                -2 * s + 3 * s**2,
            ]
        )
    else:
        local = np.array(
            [(-6 + 12 * s) / h**2, (-4 + 6 * s) / h, (6 - 12 * s) / h**2, (-2 + 6 * s) / h]
        )
    full = np.zeros((2 * (elements + 1), xi.size))
    columns = np.arange(xi.size)
    for j in range(4):
        full[2 * element + j, columns] = local[j]
    return full[2:]  # node 0 is clamped


def finite_element_modes(
    length: float, mass_per_length: float, flexural_rigidity: float, elements: int, modes: int
):
    """The lowest ``modes`` eigenmodes of a clamped Hermite-cubic beam of ``elements`` elements.

    Returns
    -------
    basis : ShapeBasis
        The mode shapes as combinations of the FE basis, normalised to ``phi_k(L) = 1``.
    frequencies : ndarray, shape (modes,)
        The FE model's own natural frequencies (rad/s).
    """
    h = length / elements
    me, ke = hermite_element_matrices(h)
    size = 2 * (elements + 1)
    mass = np.zeros((size, size))
    stiffness = np.zeros((size, size))
    for e in range(elements):
        block = slice(2 * e, 2 * e + 4)
        mass[block, block] += mass_per_length * me
        stiffness[block, block] += flexural_rigidity * ke
    mass, stiffness = mass[2:, 2:], stiffness[2:, 2:]
    # symmetric-definite generalised eigenproblem via Cholesky of the mass matrix
    chol = np.linalg.cholesky(mass)
    inv = np.linalg.inv(chol)
    eigenvalues, vectors = np.linalg.eigh(inv @ stiffness @ inv.T)
    vectors = inv.T @ vectors[:, :modes]
    vectors = vectors / vectors[-2]  # tip displacement is the second-to-last degree of freedom
    frequencies = np.sqrt(eigenvalues[:modes])

    def evaluate(derivative):
        return lambda xi: vectors.T @ _hermite_global(length, elements, xi, derivative)

    nodes, weights = [], []
    for e in range(elements):
        x, w = _gauss(e * h, (e + 1) * h, _GAUSS_POINTS_PER_ELEMENT)
        nodes.append(x)
        weights.append(w)
    basis = ShapeBasis(
        evaluate(0), evaluate(1), evaluate(2), np.concatenate(nodes), np.concatenate(weights)
    )
    return basis, frequencies


@dataclass(frozen=True, eq=False)
class LinkProperties:
    """Everything the Lagrangian needs to know about one link.

    Attributes
    ----------
    length : float
        ``L`` (m).
    mass, first_moment, inertia : float
        ``int mu``, ``int mu xi``, ``int mu xi^2`` over ``[0, L]`` (kg, kg m, kg m^2; the
        inertia is about the driving joint).
    joint_damping : float
        Viscous damping at the link's driving joint (N m s / rad).
    shape_integral, moment_integral : ndarray, shape (r,)
        ``int mu phi_k`` and ``int mu xi phi_k``.
    modal_mass, modal_stiffness, modal_damping : ndarray, shape (r, r)
        ``int mu phi phi^T``, ``int EI phi'' phi''^T`` and the modal damping matrix.
    tip_value, tip_slope : ndarray, shape (r,)
        ``phi_k(L)`` and ``phi_k'(L)``.
    basis : ShapeBasis or None
        The shape functions themselves, for drawing the deflected link and for checks.
    geometric_stiffening : bool
        Whether the axial foreshortening ``u(xi) = -1/2 int_0^xi w'^2`` enters the energies
        (docs/model.md, "Geometric stiffening").
    foreshortening, foreshortening_mass, foreshortening_moment : ndarray, shape (r, r)
        ``G = int phi' phi'^T``, ``H = int mu (L - xi) phi' phi'^T`` and
        ``J = int mu (L^2 - xi^2) / 2 phi' phi'^T`` over ``[0, L]``: the end's shortening is
        ``-1/2 Phi^T G Phi``, ``int mu u = -1/2 Phi^T H Phi``, ``int mu xi u = -1/2 Phi^T J Phi``.
        Empty (0, 0) when the link is rigid.
    """

    length: float
    mass: float
    first_moment: float
    inertia: float
    joint_damping: float
    shape_integral: np.ndarray
    moment_integral: np.ndarray
    modal_mass: np.ndarray
    modal_stiffness: np.ndarray
    modal_damping: np.ndarray
    tip_value: np.ndarray
    tip_slope: np.ndarray
    basis: ShapeBasis | None = None
    geometric_stiffening: bool = False
    foreshortening: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    foreshortening_mass: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    foreshortening_moment: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    @property
    def num_elastic(self) -> int:
        return self.tip_value.size

    @property
    def flexible(self) -> bool:
        return self.num_elastic > 0

    @property
    def natural_frequencies(self) -> np.ndarray:
        """Clamped natural frequencies (rad/s, ascending) from the modal mass and stiffness."""
        if not self.flexible:
            return np.zeros(0)
        return np.sqrt(np.sort(_generalised_eigenvalues(self.modal_stiffness, self.modal_mass)))

    def deflection(self, xi: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """``w(xi) = sum_k phi_k(xi) Phi_k`` for ``phi`` of shape (r,) or (r, m) -> (len(xi),) or
        (len(xi), m)."""
        if not self.flexible:
            return np.zeros(np.shape(xi) + np.shape(phi)[1:])
        return np.tensordot(self.basis.values(xi), phi, axes=(0, 0))

    def axial_shortening(self, xi: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """``u(xi) = -1/2 int_0^xi w'(sigma)^2 d sigma`` (zero unless the link is stiffened).

        Shapes as :meth:`deflection`. Integrated by Gauss-Legendre on each ``[0, xi]``: exact
        for the assumed modes, and within the finite elements' own accuracy for their modes.
        """
        xi = np.atleast_1d(np.asarray(xi, dtype=float))
        phi = np.asarray(phi)
        if not (self.flexible and self.geometric_stiffening):
            return np.zeros(xi.shape + phi.shape[1:], dtype=phi.dtype)
        x, w = np.polynomial.legendre.leggauss(_GAUSS_POINTS_MODES)
        sigma = np.multiply.outer(xi, 0.5 * (x + 1.0))  # (len(xi), g) on [0, xi]
        slope = np.tensordot(self.basis.slopes(sigma.ravel()), phi, axes=(0, 0))
        slope = slope.reshape(sigma.shape + phi.shape[1:])
        weights = (0.5 * xi[:, None] * w[None]).reshape(sigma.shape + (1,) * (phi.ndim - 1))
        return -0.5 * np.sum(weights * slope**2, axis=1)


def _generalised_eigenvalues(stiffness: np.ndarray, mass: np.ndarray) -> np.ndarray:
    chol = np.linalg.cholesky(mass)
    inv = np.linalg.inv(chol)
    return np.linalg.eigvalsh(inv @ stiffness @ inv.T)


def _modal_damping(stiffness: np.ndarray, mass: np.ndarray, ratio: float) -> np.ndarray:
    """``D = M V diag(2 zeta omega) V^T M`` with ``K V = M V Omega^2``, ``V^T M V = I``.

    This gives every mode of the link the same damping ratio, whatever the basis.
    """
    if ratio == 0.0:
        return np.zeros_like(mass)
    chol = np.linalg.cholesky(mass)
    inv = np.linalg.inv(chol)
    eigenvalues, vectors = np.linalg.eigh(inv @ stiffness @ inv.T)
    v = inv.T @ vectors
    omega = np.sqrt(np.maximum(eigenvalues, 0.0))
    damping = mass @ v @ np.diag(2.0 * ratio * omega) @ v.T @ mass
    return 0.5 * (damping + damping.T)


def link_properties(link) -> LinkProperties:
    """Modal integrals of one configured link (``flexbvp.config.Link``)."""
    length = float(link.length)
    mu = float(link.mass_per_length)
    empty = np.zeros(0)
    if not link.flexible:
        return LinkProperties(
            length=length,
            mass=mu * length,
            first_moment=mu * length**2 / 2.0,
            inertia=mu * length**3 / 3.0,
            joint_damping=float(link.joint_damping),
            shape_integral=empty,
            moment_integral=empty,
            modal_mass=np.zeros((0, 0)),
            modal_stiffness=np.zeros((0, 0)),
            modal_damping=np.zeros((0, 0)),
            tip_value=empty,
            tip_slope=empty,
        )
    flexural_rigidity = float(link.youngs_modulus) * float(link.second_moment)
    if link.discretization == "fem":
        basis, _ = finite_element_modes(length, mu, flexural_rigidity, link.elements, link.modes)
    else:
        basis = assumed_mode_basis(length, link.modes)
    xi, w = basis.nodes, basis.weights
    phi = basis.values(xi)
    curvature = basis.curvatures(xi)
    modal_mass = mu * (phi * w) @ phi.T
    modal_stiffness = flexural_rigidity * (curvature * w) @ curvature.T
    modal_mass = 0.5 * (modal_mass + modal_mass.T)
    modal_stiffness = 0.5 * (modal_stiffness + modal_stiffness.T)
    end = np.array([length])
    slope = basis.slopes(xi)
    stiffening = {}
    if getattr(link, "geometric_stiffening", False):
        # u(xi) = -1/2 int_0^xi w'^2; swapping the order of integration (mu uniform),
        # int mu u = -1/2 mu int (L - sigma) w'(sigma)^2 and int mu xi u has (L^2 - sigma^2) / 2
        stiffening = {
            "geometric_stiffening": True,
            "foreshortening": _symmetrised((slope * w) @ slope.T),
            "foreshortening_mass": _symmetrised(mu * (slope * (w * (length - xi))) @ slope.T),
            "foreshortening_moment": _symmetrised(
                mu * (slope * (w * (length**2 - xi**2) / 2.0)) @ slope.T
            ),
        }
    return LinkProperties(
        length=length,
        mass=mu * length,
        first_moment=mu * length**2 / 2.0,
        inertia=mu * length**3 / 3.0,
        joint_damping=float(link.joint_damping),
        shape_integral=mu * phi @ w,
        moment_integral=mu * phi @ (w * xi),
        modal_mass=modal_mass,
        modal_stiffness=modal_stiffness,
        modal_damping=_modal_damping(modal_stiffness, modal_mass, float(link.damping_ratio)),
        tip_value=basis.values(end)[:, 0],
        tip_slope=basis.slopes(end)[:, 0],
        basis=basis,
        **stiffening,
    )


def _symmetrised(matrix: np.ndarray) -> np.ndarray:
    return 0.5 * (matrix + matrix.T)

"""Links: clamped-free mode shapes, Hermite finite-element modes and the modal integrals.

Oracles: the closed-form clamped-free Euler-Bernoulli beam (frequencies, mode normalisation,
boundary conditions), the convergence theory of conforming finite elements, and adaptive
quadrature (``scipy.integrate.quad``) of the shape functions as an independent route to the
modal integrals.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import quad
from scipy.optimize import brentq

from flexbvp.config import Link
from flexbvp.model.links import (
    assumed_mode_basis,
    cantilever_roots,
    finite_element_modes,
    hermite_element_matrices,
    link_properties,
)

# beta_i L of a clamped-free Euler-Bernoulli beam, the roots of 1 + cos(x) cosh(x) = 0, as
# tabulated in the textbooks (e.g. Blevins, "Formulas for Natural Frequency and Mode Shape",
# Table 8-1; Rao, "Mechanical Vibrations", Sec. 8.5), to 7 significant digits.
TEXTBOOK_BETA_L = np.array([1.875104, 4.694091, 7.854757])

# (length m, mass per length kg/m, EI N m^2); the first is link 2 of the paper's arm (section 5;
# the area A = sqrt(12 I) is the one the built-in example fixes, docs/model.md):
# rho A = 2710 * sqrt(12 * 50e-12), EI = 71e9 * 50e-12.
BEAMS = [
    (4.0, 2710.0 * np.sqrt(12 * 50e-12), 71e9 * 50e-12),
    (1.0, 1.0, 1.0),
    (0.35, 7.8, 250.0),
]


def precise_beta_l(count):
    """Roots of the clamped-free frequency equation 1 + cos(x) cosh(x) = 0 by bracketing.

    Independent of ``cantilever_roots`` (which runs Newton on a rescaled form): the k-th root
    lies within 0.5 of (k - 1/2) pi, where cos changes sign and 1/cosh is already small.
    """
    roots = []
    for k in range(1, count + 1):
        centre = (k - 0.5) * np.pi
        roots.append(
            brentq(
                lambda x: 1.0 + np.cos(x) * np.cosh(x),
                centre - 0.5,
                centre + 0.5,
                xtol=1e-15,
                rtol=1e-15,
            )
        )
    return np.array(roots)


def closed_form_frequencies(length, mu, ei, beta_l):
    """omega_i = (beta_i L)^2 sqrt(EI / (mu L^4)) of the clamped-free beam."""
    return beta_l**2 * np.sqrt(ei / (mu * length**4))


def flexible_link(length, mu, ei, modes, discretization="modes", elements=8, damping_ratio=0.0):
    return Link(
        length=length,
        mass_per_length=mu,
        flexible=True,
        youngs_modulus=ei,
        second_moment=1.0,
        modes=modes,
        discretization=discretization,
        elements=elements,
        damping_ratio=damping_ratio,
    )


# ----------------------------------------------------------------------------- roots


def test_cantilever_roots_match_the_textbook_values():
    # the tabulated values are rounded to 6 decimals
    assert_allclose(cantilever_roots(3), TEXTBOOK_BETA_L, atol=5e-7, rtol=0)


def test_cantilever_roots_solve_the_frequency_equation():
    roots = cantilever_roots(10)
    assert roots.shape == (10,)
    assert np.all(np.diff(roots) > 0)
    assert_allclose(roots[:6], precise_beta_l(6), rtol=1e-14)
    # beyond the first few the roots are pi (k - 1/2) to within the 1/cosh term
    assert_allclose(roots[6:], np.pi * (np.arange(7, 11) - 0.5), rtol=1e-6)
    # cos x + 1/cosh x = (1 + cos x cosh x) / cosh x: the scaled residual vanishes
    assert_allclose(np.cos(roots) + 1.0 / np.cosh(roots), 0.0, atol=1e-14)


# ----------------------------------------------------------------------------- frequencies


@pytest.mark.parametrize("length, mu, ei", BEAMS)
def test_assumed_mode_frequencies_equal_the_closed_form(length, mu, ei):
    props = link_properties(flexible_link(length, mu, ei, modes=3))
    omega = props.natural_frequencies
    assert omega.shape == (3,)
    # textbook roots (7 digits): the requested 1e-4
    assert_allclose(omega, closed_form_frequencies(length, mu, ei, TEXTBOOK_BETA_L), rtol=1e-4)
    # the clamped-free eigenfunctions are exact, so Rayleigh-Ritz in them is exact too
    assert_allclose(omega, closed_form_frequencies(length, mu, ei, precise_beta_l(3)), rtol=1e-10)


def test_paper_link_first_frequency():
    # the first clamped frequency of the paper's link 2 is 1.6 rad/s (docs/model.md)
    length, mu, ei = BEAMS[0]
    omega = link_properties(flexible_link(length, mu, ei, modes=2)).natural_frequencies
    assert_allclose(omega[0], 1.875104**2 * np.sqrt(ei / (mu * length**4)), rtol=1e-6)
    assert_allclose(omega[0], 1.607, atol=5e-4)


@pytest.mark.parametrize("length, mu, ei", BEAMS)
def test_finite_element_frequencies_converge_to_the_closed_form(length, mu, ei):
    exact = closed_form_frequencies(length, mu, ei, precise_beta_l(3))
    errors = []
    for elements in (2, 4, 8, 16):
        _, omega = finite_element_modes(length, mu, ei, elements, 3)
        errors.append(omega / exact - 1.0)
    errors = np.array(errors)  # (refinement, mode)
    # consistent-mass Hermite elements are a conforming Rayleigh-Ritz method: upper bounds
    assert np.all(errors > 0)
    # the error decreases monotonically with the number of elements, for each mode
    assert np.all(np.diff(errors, axis=0) < 0)
    # ... at the h^4 rate of cubic elements (ratio 16 per halving) for the first mode
    ratios = errors[:-1, 0] / errors[1:, 0]
    assert np.all((ratios > 12) & (ratios < 17)), ratios
    _, omega = finite_element_modes(length, mu, ei, 8, 2)
    assert abs(omega[0] / exact[0] - 1) < 1e-5
    assert abs(omega[1] / exact[1] - 1) < 1e-4
    # and against the textbook roots directly, as stated
    textbook = closed_form_frequencies(length, mu, ei, TEXTBOOK_BETA_L)
    assert_allclose(omega, textbook[:2], rtol=1e-4)


def test_fem_link_frequencies_are_the_fe_model_frequencies():
    # link_properties reduces to modal mass and stiffness; their eigenvalues must be the FE ones
    length, mu, ei = 1.3, 2.0, 40.0
    _, omega = finite_element_modes(length, mu, ei, 6, 4)
    props = link_properties(
        flexible_link(length, mu, ei, modes=4, discretization="fem", elements=6)
    )
    # two routes through LAPACK (the FE eigenproblem, and the modal one after projection):
    # each rounds to about cond * eps, cond ~ (omega_max / omega_min)^2 ~ 1e3 here, and
    # SciPy releases differ in the last digits, so 1e-12 was tighter than rounding allows
    assert_allclose(props.natural_frequencies, omega, rtol=1e-10)


# ----------------------------------------------------------------------------- shapes


def _bases(length, mu, ei, modes):
    return {
        "modes": assumed_mode_basis(length, modes),
        "fem": finite_element_modes(length, mu, ei, 5, modes)[0],
    }


@pytest.mark.parametrize("kind", ["modes", "fem"])
@pytest.mark.parametrize("length, mu, ei", BEAMS)
def test_mode_shapes_are_clamped_and_normalised_to_a_unit_tip(kind, length, mu, ei):
    basis = _bases(length, mu, ei, 4)[kind]
    ends = np.array([0.0, length])
    values, slopes = basis.values(ends), basis.slopes(ends)
    assert values.shape == (4, 2)
    assert_allclose(values[:, 0], 0.0, atol=1e-13)  # phi(0) = 0
    assert_allclose(slopes[:, 0], 0.0, atol=1e-12 / length)  # phi'(0) = 0
    assert_allclose(values[:, 1], 1.0, rtol=1e-13)  # phi(L) = 1 (docs/model.md)


@pytest.mark.parametrize("length, mu, ei", BEAMS)
def test_assumed_modes_have_a_moment_free_tip(length, mu, ei):
    # clamped-free eigenfunctions: phi''(L) = 0 (no bending moment at the free end)
    basis = assumed_mode_basis(length, 5)
    beta = cantilever_roots(5) / length
    curvature_tip = basis.curvatures(np.array([length]))[:, 0]
    # the curvature scale of mode k is beta_k^2 (times the tip value 1)
    assert_allclose(curvature_tip / beta**2, 0.0, atol=1e-10)


def test_assumed_mode_derivatives_are_consistent():
    # slopes and curvatures are the derivatives of values: central differences agree
    length = 2.5
    basis = assumed_mode_basis(length, 4)
    xi = np.linspace(0.1, 2.4, 17)
    h = 1e-5
    slope_fd = (basis.values(xi + h) - basis.values(xi - h)) / (2 * h)
    curvature_fd = (basis.slopes(xi + h) - basis.slopes(xi - h)) / (2 * h)
    assert_allclose(basis.slopes(xi), slope_fd, rtol=1e-7, atol=1e-8)
    assert_allclose(basis.curvatures(xi), curvature_fd, rtol=1e-7, atol=1e-7)


def test_fe_modes_approximate_the_clamped_free_eigenfunctions():
    length, mu, ei = 1.0, 1.0, 1.0
    exact = assumed_mode_basis(length, 2)
    xi = np.linspace(0.0, length, 33)
    errors = []
    for elements in (4, 8, 16):
        fem, _ = finite_element_modes(length, mu, ei, elements, 2)
        errors.append(np.max(np.abs(fem.values(xi) - exact.values(xi)), axis=1))
    assert np.all(np.diff(errors, axis=0) < 0), errors
    assert np.all(errors[-1] < 5e-5), errors


# ----------------------------------------------------------------------------- modal integrals


@pytest.mark.parametrize("length, mu, ei", BEAMS)
def test_assumed_modal_matrices_are_diagonal_with_the_closed_form_entries(length, mu, ei):
    props = link_properties(flexible_link(length, mu, ei, modes=5))
    beta = precise_beta_l(5) / length
    # the textbook clamped-free mode cosh - cos - sigma (sinh - sin) has int_0^L phi^2 = L and
    # |phi(L)| = 2 (Blevins, Table 8-1); normalised to phi(L) = 1: int mu phi^2 = mu L / 4
    modal_mass, modal_stiffness = props.modal_mass, props.modal_stiffness
    assert_allclose(np.diag(modal_mass), mu * length / 4, rtol=1e-10)
    # and int EI phi''^2 = EI beta^4 L / 4 (phi'''' = beta^4 phi, integrated by parts)
    assert_allclose(np.diag(modal_stiffness), ei * beta**4 * length / 4, rtol=1e-9)
    # orthogonality
    off = ~np.eye(5, dtype=bool)
    assert np.max(np.abs(modal_mass[off])) < 1e-12 * np.max(np.diag(modal_mass))
    assert np.max(np.abs(modal_stiffness[off])) < 1e-12 * np.max(np.diag(modal_stiffness))
    assert_allclose(modal_mass, modal_mass.T, rtol=0, atol=0)


@pytest.mark.parametrize("kind", ["modes", "fem"])
def test_modal_integrals_equal_adaptive_quadrature(kind):
    length, mu, ei, modes = 1.7, 3.0, 20.0, 3
    elements = 5
    props = link_properties(
        flexible_link(length, mu, ei, modes, discretization=kind, elements=elements)
    )
    basis = props.basis
    # element boundaries are where the FE curvatures jump
    breaks = list(np.linspace(0, length, elements + 1)[1:-1]) if kind == "fem" else None

    def integral(f):
        return quad(f, 0.0, length, points=breaks, epsabs=1e-12, epsrel=1e-12, limit=200)[0]

    def phi(k):
        return lambda x: basis.values(np.array([x]))[k, 0]

    def curv(k):
        return lambda x: basis.curvatures(np.array([x]))[k, 0]

    a = [mu * integral(phi(k)) for k in range(modes)]
    b = [mu * integral(lambda x, k=k: x * phi(k)(x)) for k in range(modes)]
    pairs = [(k, j) for k in range(modes) for j in range(modes)]
    mass = np.reshape(
        [mu * integral(lambda x, k=k, j=j: phi(k)(x) * phi(j)(x)) for k, j in pairs], (modes, modes)
    )
    stiff = np.reshape(
        [ei * integral(lambda x, k=k, j=j: curv(k)(x) * curv(j)(x)) for k, j in pairs],
        (modes, modes),
    )
    assert_allclose(props.shape_integral, a, rtol=1e-10)
    assert_allclose(props.moment_integral, b, rtol=1e-10)
    scale_m, scale_k = np.max(np.abs(mass)), np.max(np.abs(stiff))
    assert_allclose(props.modal_mass, mass, rtol=1e-10, atol=1e-11 * scale_m)
    assert_allclose(props.modal_stiffness, stiff, rtol=1e-9, atol=1e-10 * scale_k)
    assert_allclose(props.tip_value, 1.0, rtol=1e-13)
    assert_allclose(props.tip_slope, basis.slopes(np.array([length]))[:, 0], rtol=1e-14)
    assert (props.mass, props.first_moment, props.inertia) == pytest.approx(
        (mu * length, mu * length**2 / 2, mu * length**3 / 3), rel=1e-15
    )


def test_rigid_link_properties():
    props = link_properties(Link(length=0.8, mass_per_length=2.5, joint_damping=0.3))
    assert_allclose(
        [props.mass, props.first_moment, props.inertia],
        [2.0, 2.5 * 0.32, 2.5 * 0.512 / 3],
        rtol=1e-15,
    )
    assert props.joint_damping == 0.3
    assert not props.flexible and props.num_elastic == 0 and props.basis is None
    assert props.natural_frequencies.shape == (0,)
    assert props.modal_mass.shape == (0, 0)
    assert_allclose(props.deflection(np.linspace(0, 0.8, 5), np.zeros(0)), np.zeros(5))


def test_modal_damping_gives_every_mode_the_same_ratio():
    zeta = 0.04
    for kind in ("modes", "fem"):
        props = link_properties(
            flexible_link(1.2, 2.0, 30.0, 3, discretization=kind, elements=4, damping_ratio=zeta)
        )
        m, k, d = props.modal_mass, props.modal_stiffness, props.modal_damping
        # mass-normalised eigenvectors of (K, M), found independently with scipy
        from scipy.linalg import eigh

        omega2, v = eigh(k, m)
        assert_allclose(
            v.T @ d @ v, np.diag(2 * zeta * np.sqrt(omega2)), atol=1e-12 * np.sqrt(omega2.max())
        )
        assert_allclose(d, d.T, rtol=0, atol=1e-14 * np.abs(d).max())
    undamped = link_properties(flexible_link(1.2, 2.0, 30.0, 3))
    assert_allclose(undamped.modal_damping, 0.0, atol=0)


def test_deflection_is_the_modal_sum():
    props = link_properties(flexible_link(2.0, 1.0, 5.0, 3))
    xi = np.linspace(0, 2.0, 7)
    phi = np.array([0.1, -0.02, 0.005])
    assert_allclose(props.deflection(xi, phi), props.basis.values(xi).T @ phi, rtol=1e-15)
    assert_allclose(props.deflection(np.array([2.0]), phi), [phi.sum()], rtol=1e-13)
    many = np.stack([phi, 2 * phi], axis=1)
    assert props.deflection(xi, many).shape == (7, 2)
    assert_allclose(props.deflection(xi, many)[:, 1], 2 * props.deflection(xi, phi), rtol=1e-15)


# ----------------------------------------------------------------------------- one element


def _hermite_shapes(s, h):
    """The four cubic Hermite shape functions on [0, h] at s = x / h (textbook form)."""
    return np.array(
        [1 - 3 * s**2 + 2 * s**3, h * (s - 2 * s**2 + s**3), 3 * s**2 - 2 * s**3, h * (s**3 - s**2)]
    )


def _hermite_curvatures(s, h):
    return np.array([(-6 + 12 * s) / h**2, (-4 + 6 * s) / h, (6 - 12 * s) / h**2, (-2 + 6 * s) / h])


@pytest.mark.parametrize("h", [0.25, 1.0, 3.0])
def test_hermite_element_matrices_are_the_integrals_of_the_shape_functions(h):
    mass, stiffness = hermite_element_matrices(h)
    x, w = np.polynomial.legendre.leggauss(6)
    s, w = 0.5 * (x + 1), 0.5 * h * w
    n, b = _hermite_shapes(s, h), _hermite_curvatures(s, h)
    assert_allclose(mass, (n * w) @ n.T, rtol=1e-13, atol=1e-15 * h**3)
    assert_allclose(stiffness, (b * w) @ b.T, rtol=1e-13, atol=1e-15 / h**3)
    # rigid-body motions (translation w = 1, rotation w = x) cost no strain energy
    assert_allclose(stiffness @ [1.0, 0.0, 1.0, 0.0], 0.0, atol=1e-12 / h**3)
    assert_allclose(stiffness @ [0.0, 1.0, h, 1.0], 0.0, atol=1e-12 / h**2)
    # ... and carry the element's mass h and second moment h^3 / 3 (unit mass per length)
    assert_allclose(np.array([1.0, 0.0, 1.0, 0.0]) @ mass @ [1.0, 0.0, 1.0, 0.0], h, rtol=1e-14)
    assert_allclose(np.array([0.0, 1.0, h, 1.0]) @ mass @ [0.0, 1.0, h, 1.0], h**3 / 3, rtol=1e-14)

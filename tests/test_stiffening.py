"""Geometric stiffening (docs/model.md, "Geometric stiffening") against closed forms.

- A beam clamped at the axis of a hub spinning at ``Omega``: its first natural frequency follows
  Southwell's relation ``omega^2 = omega0^2 + (K1 - 1) Omega^2`` (the in-plane form: the
  centrifugal stiffening ``K1 Omega^2`` less the softening ``Omega^2`` of the in-plane rotation),
  with ``K1`` from Rayleigh-Ritz with the first clamped-free mode, computed here by adaptive
  quadrature of the closed-form mode shape; the published value for the uniform cantilever is
  1.193 (Kane, Ryan and Banerjee 1987; Hodges and Dowell's Southwell coefficient, 1.1933).
  The linear model gives ``omega0^2 - Omega^2`` instead.
- Energy is conserved in free motion of stiffened arms (with gravity and a payload, too).
- The kinetic energy agrees with direct quadrature over the foreshortened links to second order
  in the elastic coordinates.
"""

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import quad, simpson
from test_dynamics import COMPLEX_STEP, _free_motion, flexible, rigid, robot

from flexbvp.model.arm import Arm
from flexbvp.model.geometry import link_points
from flexbvp.model.links import cantilever_roots

# the published Southwell coefficient of the first in-plane mode of a uniform cantilever
PUBLISHED_K1 = 1.193


def stiffened(length=1.0, mu=1.0, ei=100.0, modes=2, stiffening=True):
    return dataclasses.replace(flexible(length, mu, ei, modes), geometric_stiffening=stiffening)


def _rayleigh_ritz_k1() -> float:
    """``int (L^2 - x^2)/2 phi'^2 / int phi^2`` for the first clamped-free mode, L = 1."""
    beta = 1.8751040687119611  # first root of 1 + cos x cosh x = 0
    sigma = (np.cosh(beta) + np.cos(beta)) / (np.sinh(beta) + np.sin(beta))

    def phi(x):
        return np.cosh(beta * x) - np.cos(beta * x) - sigma * (np.sinh(beta * x) - np.sin(beta * x))

    def slope(x):
        return beta * (
            np.sinh(beta * x) + np.sin(beta * x) - sigma * (np.cosh(beta * x) - np.cos(beta * x))
        )

    numerator = quad(lambda x: 0.5 * (1.0 - x * x) * slope(x) ** 2, 0.0, 1.0, epsabs=1e-14)[0]
    return numerator / quad(lambda x: phi(x) ** 2, 0.0, 1.0, epsabs=1e-14)[0]


def _spinning_frequencies(arm, spin):
    """Natural frequencies of the elastic coordinates about ``Phi = 0`` with the joint turning at
    ``spin`` (prescribed, so ``thdd = 0``): ``M22 Phidd + d2(Phi) = 0`` linearised."""
    n, r = arm.num_joints, arm.num_elastic
    q0 = np.zeros(n + r)
    qd = np.zeros(n + r)
    qd[0] = spin
    step = 1e-6
    stiffness = np.zeros((r, r))
    for k in range(r):
        up, down = q0.copy(), q0.copy()
        up[n + k] += step
        down[n + k] -= step
        stiffness[:, k] = (arm.dynamics(up, qd)[1][n:] - arm.dynamics(down, qd)[1][n:]) / (2 * step)
    mass = arm.mass_matrix(q0)[n:, n:]
    eigenvalues = np.linalg.eigvals(np.linalg.solve(mass, stiffness))
    return np.sort(eigenvalues.real)


def test_rayleigh_ritz_coefficient_is_the_published_one():
    assert abs(_rayleigh_ritz_k1() - PUBLISHED_K1) < 5e-4


@pytest.mark.parametrize("ratio", [0.5, 1.0, 3.0])
def test_spinning_beam_follows_southwell_with_stiffening_and_softens_without(ratio):
    # a one-mode beam: the Rayleigh-Ritz quotient is the model's own frequency, exactly
    k1 = _rayleigh_ritz_k1()
    link = stiffened(length=1.0, mu=1.0, ei=100.0, modes=1)
    arm = Arm(robot(link))
    omega0 = (cantilever_roots(1)[0] ** 2) * np.sqrt(100.0)  # (beta L)^2 sqrt(EI / mu L^4)
    spin = ratio * omega0
    tolerance = 1e-9 * omega0**2
    expected = omega0**2 + (k1 - 1) * spin**2
    assert_allclose(_spinning_frequencies(arm, spin)[0], expected, rtol=1e-7, atol=tolerance)
    # the linear model: softened to zero at Omega = omega0, unstable beyond
    linear = Arm(robot(stiffened(length=1.0, mu=1.0, ei=100.0, modes=1, stiffening=False)))
    expected_linear = omega0**2 - spin**2
    assert_allclose(
        _spinning_frequencies(linear, spin)[0], expected_linear, rtol=1e-7, atol=tolerance
    )


def test_southwell_slope_holds_for_the_first_of_two_modes():
    # with two modes the first frequency's slope in Omega^2 at Omega = 0 is still J11 / M11 - 1
    # (first-order perturbation of an M- and K-orthogonal pair); at Omega = omega0 / 20 the
    # curvature changes it by far less than the 1e-3 asked
    k1 = _rayleigh_ritz_k1()
    arm = Arm(robot(stiffened(length=2.0, mu=0.5, ei=30.0, modes=2)))
    omega0 = arm.properties[0].natural_frequencies[0]
    spin = omega0 / 20.0
    slope = (_spinning_frequencies(arm, spin)[0] - omega0**2) / spin**2
    assert abs(slope - (k1 - 1.0)) < 1e-3 * k1


def test_free_motion_of_a_stiffened_arm_conserves_energy():
    # the paper's arm, stiffened; deflections of a few % of the length, where the second-order
    # energy holds (at deflections comparable to the length its mass matrix loses definiteness)
    arm = Arm(robot(rigid(2.0, 0.066), stiffened(4.0, 0.066, 3.55, 2)))
    y0 = np.array([0.3, 0.5, 0.05, -0.002, 0.4, -0.3, 0.1, 0.05])
    solution, kinetic, potential = _free_motion(arm, y0, 10.0)
    energy = kinetic + potential
    assert potential.max() > 1e-3 * energy[0]  # the beam works, far above the tolerance below
    assert_allclose(energy, energy[0], rtol=1e-8)


def test_free_motion_of_a_stiffened_arm_under_gravity_conserves_energy():
    arm = Arm(
        robot(
            stiffened(1.0, 2.0, 200.0, 2),
            stiffened(1.0, 1.0, 50.0, 2),
            gravity=9.81,
            payload=(0.1, 0.002),
        )
    )
    y0 = np.array([0.8, -0.4, 0.02, 0.0, 0.01, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    solution, kinetic, potential = _free_motion(arm, y0, 1.0)
    energy = kinetic + potential
    scale = np.max(kinetic) + np.max(np.abs(potential))
    assert np.max(np.abs(energy - energy[0])) <= 1e-8 * scale


def _direct_kinetic_energy(arm, q, qd):
    """``1/2 int mu |v|^2`` over the foreshortened links, complex-step velocities."""
    total = 0.0
    stations = [
        p.basis.nodes if p.flexible else np.linspace(0, p.length, 9) for p in arm.properties
    ]
    weights = [p.basis.weights if p.flexible else None for p in arm.properties]
    moving = link_points(arm, q + 1j * COMPLEX_STEP * qd, stations)
    for props, points, xi, w in zip(arm.properties, moving, stations, weights, strict=True):
        velocity = points.imag / COMPLEX_STEP
        if w is None:  # a rigid link: the speed squared is quadratic in xi, Simpson on 9 points
            total += 0.5 * props.mass / props.length * simpson(np.sum(velocity**2, 0), x=xi)
        else:
            total += 0.5 * props.mass / props.length * np.sum(w * np.sum(velocity**2, 0))
    return total


def test_kinetic_energy_agrees_with_quadrature_to_second_order():
    # the model keeps T to second order in (Phi, Phidot): the difference from the exact
    # foreshortened kinematics falls at least as the cube of the elastic amplitude
    arm = Arm(robot(rigid(1.0, 1.0), stiffened(1.5, 0.8, 20.0, 2)))
    theta, theta_dot = np.array([0.4, -0.7]), np.array([1.3, 0.9])
    phi, phi_dot = np.array([0.05, -0.02]), np.array([0.3, 0.4])
    errors = []
    for scale in (1.0, 0.5):
        q = np.concatenate([theta, scale * phi])
        qd = np.concatenate([theta_dot, scale * phi_dot])
        model = arm.energy(q, qd)[0]
        errors.append(abs(model - _direct_kinetic_energy(arm, q, qd)))
    assert errors[0] > 0  # the dropped terms are there ...
    assert errors[1] < errors[0] / 2**2.9  # ... and of third order


def test_the_flag_is_part_of_the_structure_and_so_of_the_cache_key():
    linear = Arm(robot(rigid(), stiffened(stiffening=False)))
    stiff = Arm(robot(rigid(), stiffened(stiffening=True)))
    assert linear.structure.to_json() != stiff.structure.to_json()
    assert len(stiff.params) == len(linear.params) + 3 * 3  # G, H, J: 3 upper entries each


def test_the_problem_file_field_is_validated(tmp_path):
    from cli_helpers import example_file, run

    wrong = example_file(
        tmp_path,
        replace=[
            ("      flexible: false\n", "      flexible: false\n      geometric_stiffening: true\n")
        ],
    )
    code, _, err = run(["check", str(wrong)])
    assert code == 2
    assert "robot.links[0].geometric_stiffening: only for flexible links" in err
    wrong.write_text(
        wrong.read_text()
        .replace(
            "      flexible: false\n      geometric_stiffening: true\n", "      flexible: false\n"
        )
        .replace("      modes: 2\n", "      modes: 2\n      geometric_stiffening: 3\n"),
        encoding="utf-8",
    )
    code, _, err = run(["check", str(wrong)])
    assert code == 2 and "robot.links[1].geometric_stiffening" in err

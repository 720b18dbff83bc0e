"""The residual vibration after the joints are braked at tf (flexbvp.model.free_vibration).

Oracles: the elastic momentum of a one-link beam by quadrature of its closed-form clamped-free
mode; the limit of a short, hard stop integrated through the elastic equations; the same linear
system integrated by solve_ivp; the locked arm's full (nonlinear) elastic equations.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import quad, solve_ivp
from test_dynamics import flexible, rigid, robot

from flexbvp.model.arm import Arm
from flexbvp.model.free_vibration import LockedArm, braked_rates, braked_vibration
from flexbvp.model.prescribed import elastic_response

BETA = 1.8751040687119611  # first root of 1 + cos x cosh x = 0


def _first_mode(x):
    """The first clamped-free mode on ``[0, 1]``, not normalised."""
    sigma = (np.cosh(BETA) + np.cos(BETA)) / (np.sinh(BETA) + np.sin(BETA))
    return np.cosh(BETA * x) - np.cos(BETA * x) - sigma * (np.sinh(BETA * x) - np.sin(BETA * x))


@pytest.fixture(scope="module")
def one_link():
    return Arm(robot(flexible(length=1.5, mu=2.0, ei=50.0, modes=1)))


@pytest.fixture(scope="module")
def two_link():
    # a rigid link, then a damped flexible one with two modes, under gravity, with a payload
    return Arm(
        robot(
            rigid(1.0, 3.0),
            flexible(length=1.2, mu=1.0, ei=40.0, modes=2, damping_ratio=0.02),
            gravity=9.81,
            payload=(0.2, 0.01),
        )
    )


def test_braking_a_one_link_beam_keeps_its_elastic_momentum(one_link):
    """Hub angle theta, tip-normalised mode phi(x): the beam's kinetic energy is
    ``1/2 int mu (x thd + phi Phid)^2 dx``, so the elastic momentum is
    ``thd int mu x phi + Phid int mu phi^2``, kept when the hub stops: ``Phid+ = Phid- +
    thd- int mu x phi / int mu phi^2``."""
    length, mu = 1.5, 2.0
    tip = _first_mode(1.0)

    def phi(x):
        return _first_mode(x / length) / tip

    coupling = quad(lambda x: mu * x * phi(x), 0.0, length, epsabs=1e-14)[0]
    modal_mass = quad(lambda x: mu * phi(x) ** 2, 0.0, length, epsabs=1e-14)[0]
    q, qd = np.array([0.3, 0.01]), np.array([2.0, -0.1])
    expected = -0.1 + 2.0 * coupling / modal_mass
    assert_allclose(braked_rates(one_link, q, qd), [expected], rtol=1e-6)


def test_the_brake_is_the_limit_of_a_short_hard_stop(two_link):
    """The joints decelerated uniformly to rest over ``eps``, the elastic equations integrated
    through it: as ``eps -> 0`` the elastic rates after it tend to :func:`braked_rates`."""
    q = np.array([0.4, -0.7, 0.02, -0.004])
    qd = np.array([1.2, -0.8, 0.3, 0.05])
    expected = braked_rates(two_link, q, qd)

    class HardStop:
        def __init__(self, eps):
            self.t_final = eps

        def __call__(self, t):
            t = np.minimum(np.asarray(t, dtype=float), self.t_final)
            eps = self.t_final
            theta = q[:2] + qd[:2] * (t - t * t / (2 * eps))
            return theta, qd[:2] * (1 - t / eps), -qd[:2] / eps

    errors = []
    for eps in (1e-4, 1e-5):
        _, phi_dot = elastic_response(two_link, HardStop(eps), [0.0, eps], q[2:], qd[2:])
        errors.append(np.max(np.abs(phi_dot[:, -1] - expected)))
    scale = np.max(np.abs(expected))
    assert errors[-1] < 1e-3 * scale, errors
    assert errors[-1] < errors[0] / 5, errors  # first order in eps


def test_the_locked_response_is_that_of_its_linear_system(two_link):
    locked = LockedArm.at(two_link, [0.4, -0.7])
    t = np.linspace(0.0, 3.0, 601)
    phi0, phi_dot0 = np.array([0.02, -0.004]), np.array([0.3, 0.05])
    phi = locked.response(t, phi0, phi_dot0)
    M, D, K, g = locked.mass, locked.damping, locked.stiffness, locked.load

    def rates(_t, state):
        return np.concatenate([state[2:], np.linalg.solve(M, -(D @ state[2:] + K @ state[:2] + g))])

    reference = solve_ivp(
        rates, (0, 3), np.concatenate([phi0, phi_dot0]), t_eval=t, rtol=1e-12, atol=1e-14
    )
    assert_allclose(phi, reference.y[:2], atol=1e-9 * np.max(np.abs(reference.y[:2])))
    # the model's own terms: its modal stiffness and damping, the mass at rest
    link = two_link.properties[1]
    assert_allclose(D, link.modal_damping, atol=1e-9 * np.max(np.abs(link.modal_damping)))
    assert np.any(D != 0)


def test_braked_vibration_agrees_with_the_locked_arms_full_equations(two_link):
    """The linear system against ``M22(q) Phidd + d2(q, qd) = 0`` integrated as it is, from the
    braked state: they differ by terms of second order in the small elastic motion."""
    q = np.array([0.4, -0.7, 0.002, -0.0004])
    qd = np.array([0.3, -0.2, 0.01, 0.002])
    vibration = braked_vibration(two_link, q, qd, periods=3.0)
    start = np.concatenate([q[2:], braked_rates(two_link, q, qd)])

    def rates(_t, state):
        now = np.concatenate([q[:2], state[:2]])
        blocks = two_link.partitioned(now, np.concatenate([np.zeros(2), state[2:]]))
        return np.concatenate([state[2:], np.linalg.solve(blocks["M22"], -blocks["d2"])])

    full = solve_ivp(rates, (0, vibration.t[-1]), start, t_eval=vibration.t, rtol=1e-11, atol=1e-14)
    amplitude = np.max(np.abs(full.y[:2]))
    assert_allclose(vibration.phi, full.y[:2], atol=1e-3 * amplitude)
    assert vibration.period == pytest.approx(
        2 * np.pi / LockedArm.at(two_link, q[:2]).frequencies()[0]
    )


def test_a_beam_stopped_with_its_hub_vibrates_although_it_arrived_straight(one_link):
    """Problem 1's case: the beam arrives undeflected and moving with the hub; braking the hub
    sets it swinging (dropping the joints' impulse would leave it at rest)."""
    vibration = braked_vibration(one_link, np.array([0.0, 0.0]), np.array([1.0, 0.0]), 5.0)
    assert vibration.largest > 1e-3
    resting = braked_vibration(one_link, np.array([0.0, 0.0]), np.array([0.0, 0.0]), 5.0)
    assert resting.largest == 0.0

"""Second-order check of an extremal: Jacobi's condition (no conjugate point).

Pontryagin's conditions are only necessary: a solution of the boundary problem is a stationary
point of the cost, and continuation can follow a branch of them past the point where it stops
being a minimum. The second-order test used here is the classical one for a problem with fixed
initial state, a final state free or partly fixed, and no terminal cost, whose Hamiltonian is
strictly convex in the control (for flexbvp's problems ``H_uu = 2 R``: the reduced dynamics are
affine in ``u``).

Let ``J(t)`` be the Jacobian of the state-costate system ``y' = [f; -H_x]`` with the control
eliminated by ``H_u = 0`` (what ``fun_jac`` of the boundary problem is). The perturbations that
satisfy the linearised terminal condition ``dlambda(tf) = 0`` are ``W(t) c`` with

    W' = J W,    W(tf) = [I; 0],    W = [X; Lambda]  (each block N x N).

(A state fixed at ``tf`` has ``dx_k(tf) = 0`` and ``dlambda_k(tf)`` free instead: its column
of ``W(tf)`` is ``e_{N+k}``. ``X`` is then singular at ``tf`` and numerically singular for a while
before it, where the sign of ``det X`` is rounding: signs are compared only at nodes where
``sigma_min(X)`` passes :data:`RELIABLE_SIGMA`, each with the last such node.)

A conjugate point is a time ``t_c < tf`` at which ``X(t_c)`` is singular: then the second
variation vanishes on a perturbation that is zero on ``[0, t_c]``, and
``P = Lambda X^-1`` (the backward Riccati solution of the accessory problem) escapes to
infinity there.

- No conjugate point in ``[0, tf]`` (with ``H_uu > 0``): the extremal is a strict weak local
  minimum (sufficient condition).
- A conjugate point inside ``(0, tf)``: it is not a minimum (Jacobi's necessary condition);
  a cheaper trajectory exists nearby.

The sweep runs backward over the solver's mesh with fourth-order Magnus steps,
``W(t_k) = expm(-Omega_k) W(t_{k+1})`` with ``Omega_k`` from ``J`` at the two Gauss points of
the interval; intervals are split where ``max |Re eig J| h`` is large so nothing overflows.
The exponential keeps the stiff modes exact where ``J`` is nearly constant, which is what the
singularly perturbed problems need. Measured on the paper arm's non-minimal extremal
(``tests/test_conjugate_points.py``): on the solver's own mesh ``det X`` changes sign between
the nodes at 1.2756 and 1.2783 s (interpolated: 1.2781 s), around the 1.27564 s at which an
adaptive Radau integration of the Riccati equation escapes; the second-order midpoint rule
on the same mesh gave 1.308 s. After every step the columns are orthonormalised
(``W <- W R^-1`` from a QR factorisation with ``diag R > 0``): this changes neither the
subspace nor the sign of ``det X``, so a conjugate point shows as a sign change of ``det X``
between two nodes, and ``sigma_min(X)`` of the orthonormal basis measures how far the subspace
is from one (1 at ``tf``; 0 at a conjugate point; in the balanced coordinates of the sweep).

What the sign test cannot see: two conjugate points in one mesh interval, or one where ``X``
loses two ranks at once (``det X`` then keeps its sign). Both need a coincidence (in the tests:
two identical decoupled oscillators); generic extremals have simple, separated conjugate
points.

Nothing here imports SymPy.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import matrix_balance

__all__ = ["JacobiCheck", "expm_stack", "jacobi_check"]

#: Intervals are split so that ``max |Re eig J(t_mid)| h`` stays below this: one step's
#: propagator then grows by about ``e^40`` at most, far from overflow.
MAX_STEP_GROWTH = 40.0
#: ``det X`` of the orthonormal basis has a trustworthy sign only where ``sigma_min(X)`` is
#: well above the sweep's errors. With fixed final states ``X(tf)`` is singular and
#: ``sigma_min(X)`` grows from 0 as a power of ``tf - t`` (the higher, the more integrators
#: between the control and a fixed component); until it passes this value the sign of ``det X``
#: is rounding, and no conjugate point is looked for. Measured on the rest-to-rest example's
#: optimum at R = 1e-4: with 1e-14 the sign noise gives a conjugate point at 3.97 s of 4 s; from
#: 1e-12 up none; with 1e-10 the stretch not looked at is the last 0.09 s.
RELIABLE_SIGMA = 1e-10
#: Degree of the Taylor polynomial of :func:`expm_stack`: its truncation error at a norm of 1/2,
#: ``0.5^14 / 14! = 7e-16``, is at the rounding of double precision.
TAYLOR_DEGREE = 13


@dataclass(frozen=True)
class JacobiCheck:
    """The outcome of :func:`jacobi_check`.

    Attributes
    ----------
    conjugate_point : float or None
        The latest conjugate point in ``[a, b)`` (linearly interpolated between the nodes
        where ``det X`` changes sign), or None.
    min_sigma : float
        The smallest ``sigma_min(X)`` of the orthonormalised basis over the nodes before
        ``tf``: 1 means the perturbation subspace stays as far from a conjugate point as at
        ``tf``. With fixed final states it tends to 0 towards ``tf``, where ``X`` is singular.
    min_sigma_time : float
        Where it is reached.
    steps : int
        Matrix-exponential steps taken.
    unavailable : str
        Empty when the check ran; otherwise why it could not (see :meth:`not_available`).
    """

    conjugate_point: float | None
    min_sigma: float
    min_sigma_time: float
    steps: int
    unavailable: str = ""

    @classmethod
    def not_available(cls, reason: str) -> JacobiCheck:
        """The outcome when the trajectory cannot be checked (e.g. a failed solve's iterate)."""
        return cls(None, float("nan"), float("nan"), 0, reason)

    @property
    def checked(self) -> bool:
        return not self.unavailable

    @property
    def minimum(self) -> bool:
        """The check ran and found no conjugate point: the sufficient condition holds."""
        return self.checked and self.conjugate_point is None

    def to_dict(self) -> dict:
        return {
            "checked": self.checked,
            "local_minimum": self.minimum if self.checked else None,
            "conjugate_point": self.conjugate_point,
            "min_sigma": self.min_sigma if self.checked else None,
            "min_sigma_time": self.min_sigma_time if self.checked else None,
            "steps": self.steps,
            "unavailable": self.unavailable,
        }

    def describe(self) -> str:
        """One line for warnings and reports, starting with "second-order check: "."""
        if not self.checked:
            return f"second-order check: not available ({self.unavailable})"
        if self.minimum:
            return (
                "second-order check: no conjugate point on [0, tf] (Jacobi's condition holds; "
                f"closest approach sigma_min(X) = {self.min_sigma:.2g} at t = "
                f"{self.min_sigma_time:.4g} s): a local minimum"
            )
        return (
            f"second-order check: conjugate point at t = {self.conjugate_point:.3g} s, so this "
            "extremal is a stationary point but not a minimum; a cheaper trajectory exists "
            "nearby (try another start of the continuation, or a direct method)"
        )


def jacobi_check(
    t: np.ndarray,
    jacobian: Callable[[np.ndarray], np.ndarray],
    fixed: Sequence[int] = (),
) -> JacobiCheck:
    """Look for a conjugate point of an extremal with fixed initial state.

    Parameters
    ----------
    t : ndarray, shape (m,)
        A strictly increasing mesh of ``[a, b]`` that resolves the solution (a solver's mesh).
    jacobian : callable
        ``jacobian(t) -> ndarray, shape (2N, 2N, p)``: ``d y' / d y`` of the state-costate
        system along the extremal at the times ``t`` (shape ``(p,)``); the first ``N``
        components of ``y`` are the states.
    fixed : sequence of int, optional
        The states fixed at ``b`` (their costates are free there). Their perturbations must
        vanish at ``b``, so ``W(b)`` has ``e_{N + k}`` instead of ``e_k`` for each fixed
        ``k``; ``X(b)`` is then singular, and conjugate points are looked for in ``[a, b)``.

    Returns
    -------
    JacobiCheck

    A conjugate point found on ``t`` is looked for again on ``t`` with every interval halved,
    whose answer is kept: a solver's mesh resolves the solution, not always the propagation of
    the perturbations, whose Jacobian can vary much faster (under a state limit's penalty on an
    active arc its curvature grows like the inverse cube of the gap; docs/solver.md, "Second-order
    check", has the case that showed it).
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise ValueError("`t` must be a strictly increasing 1-d mesh of at least 2 points.")
    check = _check_on(t, jacobian, fixed)
    if check.conjugate_point is None:
        return check
    halved = np.sort(np.concatenate([t, 0.5 * (t[:-1] + t[1:])]))
    return _check_on(halved, jacobian, fixed)


def _check_on(t: np.ndarray, jacobian, fixed) -> JacobiCheck:
    """:func:`jacobi_check` on the mesh ``t`` alone."""
    points, raw = _gauss_jacobians(t, jacobian)
    balance, (a1, a2) = _balanced(raw)
    refined = _split_long_steps(t, (a1, a2))
    if refined.size > t.size:
        t = refined
        # the intervals the split left whole have the same Gauss points: their Jacobians are
        # not evaluated again
        points, raw = _gauss_jacobians(t, jacobian, known=(points, raw))
        balance, (a1, a2) = _balanced(raw)
    h = np.diff(t)
    N = a1.shape[1] // 2
    # Fourth-order Magnus step over [t_k, t_k+1]; its inverse propagates backward.
    step = h[:, None, None]
    omega = 0.5 * step * (a1 + a2) + math.sqrt(3.0) / 12.0 * step**2 * (a2 @ a1 - a1 @ a2)
    propagators = expm_stack(-omega)

    fixed = sorted({int(k) for k in fixed})
    if any(not 0 <= k < N for k in fixed):
        raise ValueError(f"`fixed` must hold state indices in [0, {N}), but is {fixed}.")
    start = np.vstack([np.eye(N), np.zeros((N, N))])
    for k in fixed:
        start[[k, N + k], k] = 0.0, 1.0
    final_basis, _ = _orthonormal(start / balance[:, None])
    bases = _node_bases(propagators, omega, final_basis)
    sigmas = np.linalg.svd(bases[:, :N], compute_uv=False)[:, -1]
    dets = np.linalg.det(bases[:, :N])

    conjugate = None
    min_sigma, min_time = 1.0, float(t[-1])
    # the last node whose det X has a trustworthy sign: (time, det there, in the basis of then)
    reliable = (float(t[-1]), 1.0) if not fixed else None
    for k in range(h.size - 1, -1, -1):
        sigma = float(sigmas[k])
        if sigma < min_sigma:
            min_sigma, min_time = sigma, float(t[k])
        if conjugate is not None or sigma <= RELIABLE_SIGMA:
            continue
        # det X(t_k) in the column basis of the last reliable node: the orthonormalisations
        # since then only divide by det of positive-diagonal triangles, which keeps its sign
        here = float(dets[k])
        if reliable is not None and np.sign(here) != np.sign(reliable[1]):
            later_time, later = reliable
            if later_time == float(t[k + 1]):
                # det X(t_k) in the basis of t_k+1, as ``later`` is
                following = bases[k + 1] if k + 1 < h.size else final_basis
                earlier = float(np.linalg.det((propagators[k] @ following)[:N]))
                conjugate = float(t[k + 1] - h[k] * later / (later - earlier))
            else:  # a sign change across nodes of unreliable sign: the midpoint of the gap
                conjugate = 0.5 * (later_time + float(t[k]))
            continue
        reliable = (float(t[k]), here)
    return JacobiCheck(conjugate, min_sigma, min_time, int(h.size))


#: The sweep orthonormalises the basis once per group of consecutive steps whose propagators'
#: condition numbers multiply to at most ``e^GROUP_LOG_CONDITION`` (each bounded by
#: ``exp(2 |Omega_k|_1)``): within a group the columns lose at most four of their sixteen
#: digits to the growing modes, and every node's basis is then orthonormalised from its
#: group's end in one batched QR. At most ``GROUP_STEPS`` steps make a group.
GROUP_LOG_CONDITION = math.log(1e4)
GROUP_STEPS = 64


def _node_bases(propagators, omega, final_basis):
    """The orthonormal basis (positive-diagonal QR) of ``W(t_k)`` at every node but the last,
    shape (m-1, 2N, N), from ``propagators[k]`` (``W(t_k) = P_k W(t_k+1)``) and the basis at the
    last node.

    The same bases as orthonormalising after every step (the Q of a QR with positive diagonal
    is that of the matrix times any positive-diagonal triangle), in a Python loop over groups
    of steps (``GROUP_LOG_CONDITION``) instead of over steps: on problem 1's 1397 intervals the
    per-step loop (a QR, an SVD and a determinant each) was three quarters of the check.
    """
    steps = propagators.shape[0]
    cost = 2.0 * np.abs(omega).sum(axis=1).max(axis=1)
    # group ends, sweeping backward: the group of step k ends at node end[k]
    end = np.empty(steps, dtype=int)
    group_end, used, length = steps, 0.0, 0
    for k in range(steps - 1, -1, -1):
        if length and (used + cost[k] > GROUP_LOG_CONDITION or length >= GROUP_STEPS):
            group_end, used, length = k + 1, 0.0, 0
        end[k] = group_end
        used += cost[k]
        length += 1
    depth = end - 1 - np.arange(steps)  # steps after k within its group
    # partial products P_k P_k+1 ... P_end-1, batched over the groups, one depth at a time
    partial = np.empty_like(propagators)
    last = depth == 0
    partial[last] = propagators[last]
    for d in range(1, int(depth.max(initial=0)) + 1):
        at = np.flatnonzero(depth == d)
        partial[at] = propagators[at] @ partial[at + 1]
    # the basis at each group's end (the next group's start), sweeping backward over groups
    firsts = np.flatnonzero(np.r_[True, end[1:] != end[:-1]])
    group = np.cumsum(np.r_[True, end[1:] != end[:-1]]) - 1  # the group of every step
    at_end = np.empty((firsts.size,) + final_basis.shape)
    basis = final_basis
    for g in range(firsts.size - 1, -1, -1):
        at_end[g] = basis
        basis = _orthonormal(partial[firsts[g]] @ basis)[0]
    q, r = np.linalg.qr(partial @ at_end[group])
    return q * np.sign(np.diagonal(r, axis1=1, axis2=2))[:, None, :]


def expm_stack(a: np.ndarray) -> np.ndarray:
    """``expm`` of every matrix of a stack, shape (p, n, n), in batched NumPy operations.

    Why not ``scipy.linalg.expm``: on a stack it treats one matrix at a time, seconds for a
    mesh of thousands (benchmarks/results/search_design.md). This is scaling and squaring with
    a Taylor polynomial: each matrix is scaled by ``2^-s`` to a 1-norm of at most 1/2, where
    the degree-``TAYLOR_DEGREE`` truncation error is below ``0.5^14 / 14! = 7e-16`` relative,
    then squared back ``s`` times (each matrix its own ``s``).
    """
    a = np.asarray(a, dtype=float)
    norms = np.abs(a).sum(axis=1).max(axis=1)
    squarings = np.maximum(0, np.ceil(np.log2(np.maximum(norms, 1e-300) / 0.5))).astype(int)
    scaled = a / (2.0**squarings)[:, None, None]
    identity = np.broadcast_to(np.eye(a.shape[1]), a.shape)
    # Horner: I + A (I + A/2 (I + A/3 (...)))
    result = identity + scaled / TAYLOR_DEGREE
    for k in range(TAYLOR_DEGREE - 1, 0, -1):
        result = identity + (scaled @ result) / k
    for level in range(int(squarings.max(initial=0))):
        more = squarings > level
        result[more] = result[more] @ result[more]
    return result


def _orthonormal(w):
    """``Q`` of ``w = Q R`` with ``diag R > 0`` (keeps the sign of ``det`` of any block)."""
    q, r = np.linalg.qr(w)
    return q * np.sign(np.diag(r)), r


def _stacked(jacobian, t):
    """``jacobian(t)`` with the points first, shape (p, 2N, 2N), checked."""
    jac = np.asarray(jacobian(t), dtype=float)
    if jac.ndim != 3 or jac.shape[0] != jac.shape[1] or jac.shape[0] % 2 or jac.shape[2] != t.size:
        raise ValueError(
            f"`jacobian` is expected to return shape (2N, 2N, {t.size}), but returned {jac.shape}."
        )
    if not np.all(np.isfinite(jac)):
        raise ValueError("`jacobian` returned non-finite values along the trajectory.")
    return np.moveaxis(jac, -1, 0)


def _gauss_jacobians(t, jacobian, known=None):
    """``(points, [j1, j2])``: the two Gauss points of every interval of ``t`` (each shape
    (m-1,)) and ``jacobian`` there, points first (each (m-1, 2N, 2N)).

    ``known``: an earlier ``(points, jacobians)`` of this function; a point found in it (the
    same time, to the bit) takes its value from there instead of a new evaluation of
    ``jacobian``, which is called once, on the other points.
    """
    h = np.diff(t)
    offset = math.sqrt(3.0) / 6.0
    points = [t[:-1] + (0.5 + side * offset) * h for side in (-1.0, 1.0)]
    if known is None:
        return points, [_stacked(jacobian, at) for at in points]
    everywhere = np.concatenate(points)
    old_points = np.concatenate(known[0])
    old_values = np.concatenate(known[1])
    order = np.argsort(old_points, kind="stable")
    where = np.minimum(np.searchsorted(old_points, everywhere, sorter=order), order.size - 1)
    source = order[where]
    found = old_points[source] == everywhere
    values = np.empty((everywhere.size,) + old_values.shape[1:])
    values[found] = old_values[source[found]]
    if not np.all(found):
        values[~found] = _stacked(jacobian, everywhere[~found])
    return points, np.split(values, 2)


def _balanced(gauss):
    """``(balance, [a1, a2])``: the Jacobians at the Gauss points (:func:`_gauss_jacobians`)
    balanced by one constant diagonal similarity ``D^-1 J D``, ``balance = diag(D)``.

    The similarity balances the blocks (the costate coupling is of order 1 / R, the rest of
    order 1): expm then needs a few squarings instead of twenty, and a norm bounds the
    eigenvalues tightly (:func:`_split_long_steps`). Scaling the rows of W by positive
    constants changes neither where X is singular nor the sign of det X.
    """
    _, (balance, _) = matrix_balance(
        np.mean(np.abs(gauss[0]), axis=0), permute=False, separate=True
    )
    return balance, [jac * balance[None, None, :] / balance[None, :, None] for jac in gauss]


def _split_long_steps(t, balanced):
    """``t`` refined so that no step grows by more than about ``e^MAX_STEP_GROWTH``;
    ``balanced`` the balanced Jacobians at its Gauss points (:func:`_balanced`).

    The growth of a step is bounded with the spectral abscissa ``max |Re eig J| h``, not with a
    norm of ``J``: the coupling block of the costates is of order ``1 / R`` (1e6 on the paper's
    problems) while the rates are of order 1e3, and a norm would ask for a hundred times more
    steps. A norm of the *balanced* ``J`` (similar to ``J``: the same eigenvalues) bounds the
    spectral radius too, and is nearly as tight: the eigenvalues are computed only where it
    exceeds ``MAX_STEP_GROWTH`` (benchmarks/results/search_design.md).
    """
    h = np.diff(t)
    growth = np.zeros(h.size)
    for jac in balanced:
        bound = np.abs(jac).sum(axis=2).max(axis=1) * h
        large = bound > MAX_STEP_GROWTH
        if np.any(large):
            bound[large] = np.max(np.abs(np.linalg.eigvals(jac[large]).real), axis=1) * h[large]
        growth = np.maximum(growth, bound)
    pieces = np.maximum(1, np.ceil(growth / MAX_STEP_GROWTH)).astype(int)
    if np.all(pieces == 1):
        return t
    parts = [t[:1]]
    for start, length, count in zip(t[:-1], h, pieces, strict=True):
        parts.append(start + length * np.arange(1, count + 1) / count)
    refined = np.concatenate(parts)
    refined[-1] = t[-1]
    return refined

"""The validated, fixed part of one shooting solve: :class:`ShootingSetup`.

Everything a solve decides before its first integration lives here: the checked guess, the
scaling, the arcs and the integrator, the callbacks (finite differences where no Jacobian is
given) and the boundary-condition row weights. Input errors are raised here, at the public
boundary, as ``ValueError`` with one line naming the input.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..base import BVP, NonFiniteGuess
from . import arcs as arc_rules
from .tolerances import IVP_METHODS, ivp_tolerances

__all__ = ["DENSE_UNKNOWNS", "EPS", "Counted", "ShootingSetup", "non_negative_int"]

EPS = np.finfo(float).eps

#: Default of the ``dense_unknowns`` option: up to this many unknowns (``K * n``) the Newton
#: systems are solved dense (an SVD per iteration); above, by sparse LU. At 300 unknowns an SVD
#: costs about as much as one integration of the arcs; it grows as the cube.
DENSE_UNKNOWNS = 300


class Counted:
    """A ``fun(t, y)``-style callable that counts the points it is evaluated on."""

    def __init__(self, func: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> None:
        self.func = func
        self.points = 0

    def __call__(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
        self.points += np.size(t)
        return self.func(t, y)


@dataclass(frozen=True, eq=False)
class ShootingSetup:
    """Arcs, scaling, tolerances and callbacks of one shooting solve, fixed before it starts.

    Build it with :meth:`from_inputs`, which validates every input. The only state that changes
    afterwards is the point counters of ``fun`` and ``fun_jac`` (``Counted.points``), which
    include the evaluations made here on the guess.

    Attributes
    ----------
    bvp : BVP
        The problem as given.
    t_guess : ndarray, shape (m,)
        The guess mesh, its ends snapped to ``[a, b]``.
    y_guess : ndarray, shape (n, m)
        The guess at ``t_guess``.
    scale : ndarray, shape (n,)
        ``bvp.scale``, or ones: the unknowns are ``y / scale``.
    tol : float
        The largest scaled residual accepted.
    t_arcs : ndarray, shape (K + 1,)
        The arc boundaries, from ``a`` to ``b``.
    ivp_method : str
        The ``solve_ivp`` method the arcs are integrated by.
    max_iterations : int
        The budget of residual evaluations (integrations with sensitivities).
    dense_unknowns : int
        Up to this many unknowns ``K * n`` the Newton systems are solved dense, above by
        sparse LU (see :attr:`dense`).
    verbose : int
        0, 1 or 2.
    fun, fun_jac : Counted
        ``bvp.fun`` and ``bvp.fun_jac`` (or its forward differences), counting points.
    bc_jac : callable
        ``bvp.bc_jac``, or its forward differences.
    bc_weight : ndarray, shape (n,)
        Each boundary-condition row is multiplied by this: the inverse of the largest entry of
        its Jacobian with respect to the scaled unknowns, at the guess.
    notes : tuple of str
        What the message should mention (finite differences, a clamped arc count).
    growth_rate : float
        The largest growth rate ``g`` estimated on the guess.
    growth_per_arc : float
        The largest ``g h`` estimated over the arcs.
    deadline : float or None
        ``time.perf_counter()`` value after which an integration stops (``TimeLimitReached``),
        checked at every evaluation of the right-hand side.
    """

    bvp: BVP
    t_guess: np.ndarray
    y_guess: np.ndarray
    scale: np.ndarray
    tol: float
    t_arcs: np.ndarray
    ivp_method: str
    max_iterations: int
    dense_unknowns: int
    verbose: int
    fun: Counted
    fun_jac: Counted
    bc_jac: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
    bc_weight: np.ndarray
    notes: tuple[str, ...]
    growth_rate: float
    growth_per_arc: float
    deadline: float | None = None

    @property
    def n(self) -> int:
        """The number of components of ``y``."""
        return self.bvp.n

    @property
    def b(self) -> float:
        """The right end of the interval."""
        return float(self.bvp.b)

    @property
    def K(self) -> int:
        """The number of arcs."""
        return self.t_arcs.size - 1

    @property
    def h(self) -> np.ndarray:
        """The arc lengths, shape (K,)."""
        return np.diff(self.t_arcs)

    @property
    def rtol(self) -> float:
        """The integrator's ``rtol`` (see :func:`~.propagation.ivp_tolerances`)."""
        return ivp_tolerances(self.tol, self.K, self.scale)[0]

    @property
    def atol_y(self) -> np.ndarray:
        """The integrator's ``atol`` on ``y``, shape (n,)."""
        return ivp_tolerances(self.tol, self.K, self.scale)[1]

    @property
    def dense(self) -> bool:
        """Whether the Newton systems are solved dense (``K * n <= dense_unknowns``)."""
        return self.K * self.n <= self.dense_unknowns

    @property
    def jacobian_source(self) -> str:
        """``"analytic"`` when ``bvp.fun_jac`` is given, else ``"finite-difference"``."""
        return "finite-difference" if self.bvp.fun_jac is None else "analytic"

    @classmethod
    def from_inputs(
        cls,
        bvp: BVP,
        t: np.ndarray,
        y: np.ndarray,
        *,
        tol: float = 1e-6,
        max_nodes: int = 100000,
        arcs: int | np.ndarray | None = None,
        ivp_method: str | None = None,
        max_iterations: int = 50,
        dense_unknowns: int = DENSE_UNKNOWNS,
        verbose: int = 0,
        deadline: float | None = None,
    ) -> ShootingSetup:
        """Validate the inputs of :func:`flexbvp.solvers.shooting.solve` and fix the setup.

        The options mean what they mean there. Raises ``ValueError`` for malformed input.
        """
        if not isinstance(bvp, BVP):
            raise ValueError(
                "`bvp` is expected to be a flexbvp.solvers.BVP, but actually is "
                f"{type(bvp).__name__}."
            )
        n = _positive_int(bvp.n, "bvp.n")
        a, b = float(bvp.a), float(bvp.b)
        if not (math.isfinite(a) and math.isfinite(b) and a < b):
            raise ValueError(f"`bvp.a` < `bvp.b` must be finite, but [a, b] = [{a}, {b}].")
        t = _checked_mesh(t, a, b)
        y = _checked_guess(y, n, t.size)
        scale = _checked_scale(bvp.scale, n)
        tol = _checked_tol(tol)
        max_nodes = _positive_int(max_nodes, "max_nodes")
        max_iterations = _positive_int(max_iterations, "max_iterations")
        dense_unknowns = non_negative_int(dense_unknowns, "dense_unknowns")
        if isinstance(verbose, bool) or verbose not in (0, 1, 2):
            raise ValueError(f"`verbose` must be 0, 1 or 2, but is {verbose!r}.")
        if ivp_method is not None and ivp_method not in IVP_METHODS:
            known = ", ".join(repr(name) for name in IVP_METHODS)
            raise ValueError(f"`ivp_method` must be one of {known} or None, but is {ivp_method!r}.")
        t_arcs = None if arcs is None else _checked_arcs(arcs, a, b, max_nodes)

        notes = []
        fun = Counted(bvp.fun)
        _check_return(fun(t, y), (n, t.size), "fun")
        if bvp.fun_jac is None:
            fun_jac = Counted(_fd_fun_jac(fun, scale))
            notes.append("fun_jac not given: forward-difference df/dy in the variational equations")
        else:
            fun_jac = Counted(bvp.fun_jac)
        _check_return(fun_jac(t, y), (n, n, t.size), "fun_jac")
        _check_return(bvp.bc(y[:, 0], y[:, -1]), (n,), "bc")
        if bvp.bc_jac is None:
            bc_jac = _fd_bc_jac(bvp.bc, scale)
            notes.append("bc_jac not given: forward-difference bc Jacobian")
        else:
            bc_jac = bvp.bc_jac
        jacs = bc_jac(y[:, 0], y[:, -1])
        if len(jacs) != 2:
            raise ValueError(
                f"`bc_jac` is expected to return (dbc_dya, dbc_dyb), but returned {len(jacs)} "
                "items."
            )
        dbc_dya = _check_return(jacs[0], (n, n), "bc_jac[0]")
        dbc_dyb = _check_return(jacs[1], (n, n), "bc_jac[1]")

        samples = arc_rules.sample_indices(t.size)
        t_samples = t[samples]
        jac = _check_return(fun_jac(t_samples, y[:, samples]), (n, n, samples.size), "fun_jac")
        growth, radius = arc_rules.spectral_rates(jac)
        if t_arcs is None:
            k_max = min(arc_rules.MAX_ARCS, max_nodes)
            t_arcs, wanted = arc_rules.place_arcs(t_samples, growth, radius, k_max)
            if wanted > k_max:
                notes.append(f"the growth rate asks for {wanted} arcs, clamped to {k_max}")
        growth_per_arc = arc_rules.growth_per_arc(t_samples, growth, t_arcs)
        if ivp_method is None:
            ivp_method = "Radau" if growth_per_arc > arc_rules.STIFF_GROWTH else "DOP853"

        # Each bc row divided by its largest entry with respect to the scaled unknowns.
        row_size = np.max(np.abs(np.hstack([dbc_dya * scale, dbc_dyb * scale])), axis=1)
        bc_weight = 1.0 / np.where(row_size > 0, row_size, 1.0)

        return cls(
            bvp=bvp,
            t_guess=t,
            y_guess=y,
            scale=scale,
            tol=tol,
            t_arcs=t_arcs,
            ivp_method=ivp_method,
            max_iterations=max_iterations,
            dense_unknowns=dense_unknowns,
            verbose=verbose,
            fun=fun,
            fun_jac=fun_jac,
            bc_jac=bc_jac,
            bc_weight=bc_weight,
            notes=tuple(notes),
            growth_rate=float(growth.max()),
            growth_per_arc=growth_per_arc,
            deadline=deadline,
        )


# --------------------------------------------------------------------------------------------
# Validation: each helper checks one input and returns its normalised copy


def _positive_int(value: object, name: str) -> int:
    number = _integer(value, name, "a positive integer")
    if number < 1:
        raise ValueError(f"`{name}` must be a positive integer, but is {number}.")
    return number


def non_negative_int(value: object, name: str) -> int:
    number = _integer(value, name, "a non-negative integer")
    if number < 0:
        raise ValueError(f"`{name}` must be a non-negative integer, but is {number}.")
    return number


def _integer(value: object, name: str, kind: str) -> int:
    if isinstance(value, bool):
        raise ValueError(f"`{name}` must be {kind}, but is {value!r}.")
    try:
        return operator.index(value)
    except TypeError:
        raise ValueError(f"`{name}` must be {kind}, but is {value!r}.") from None


def _check_return(value: object, shape: tuple[int, ...], name: str) -> np.ndarray:
    value = np.asarray(value, dtype=float)
    if value.shape != shape:
        raise ValueError(
            f"`{name}` return is expected to have shape {shape}, but actually has {value.shape}."
        )
    if not np.all(np.isfinite(value)):
        raise NonFiniteGuess(f"`{name}` returned non-finite values on the initial guess.")
    return value


def _check_span(values: np.ndarray, a: float, b: float, name: str) -> np.ndarray:
    """Snap the ends of ``values`` to ``a`` and ``b`` if within rounding, else raise."""
    span_tol = 1e-12 * (b - a)
    if abs(values[0] - a) > span_tol or abs(values[-1] - b) > span_tol:
        raise ValueError(
            f"`{name}` must span [a, b] = [{a:g}, {b:g}], but spans "
            f"[{values[0]:g}, {values[-1]:g}]."
        )
    values = values.copy()
    values[0], values[-1] = a, b
    return values


def _checked_mesh(t: np.ndarray, a: float, b: float) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"`t` must be 1-dimensional, but has shape {t.shape}.")
    if t.size < 2:
        raise ValueError(f"`t` must contain at least 2 points, but has {t.size}.")
    if not np.all(np.isfinite(t)):
        raise ValueError("`t` must be finite.")
    if np.any(np.diff(t) <= 0):
        raise ValueError("`t` must be strictly increasing.")
    return _check_span(t, a, b, "t")


def _checked_guess(y: np.ndarray, n: int, m: int) -> np.ndarray:
    y = np.asarray(y, dtype=float)
    if y.ndim != 2:
        raise ValueError(f"`y` must be 2-dimensional, but has shape {y.shape}.")
    if y.shape[0] != n:
        raise ValueError(f"`y` is expected to have {n} rows, but actually has {y.shape[0]}.")
    if y.shape[1] != m:
        raise ValueError(f"`y` is expected to have {m} columns, but actually has {y.shape[1]}.")
    if not np.all(np.isfinite(y)):
        raise ValueError("`y` must be finite.")
    return y


def _checked_scale(scale: np.ndarray | None, n: int) -> np.ndarray:
    if scale is None:
        return np.ones(n)
    scale = np.asarray(scale, dtype=float)
    if scale.shape != (n,):
        raise ValueError(
            f"`bvp.scale` is expected to have shape {(n,)}, but actually has {scale.shape}."
        )
    if not np.all(np.isfinite(scale) & (scale > 0)):
        raise ValueError("`bvp.scale` must be finite and positive.")
    return scale


def _checked_tol(tol: float) -> float:
    tol = float(tol)
    if not (math.isfinite(tol) and tol > 0):
        raise ValueError(f"`tol` must be positive and finite, but is {tol}.")
    if tol < 100 * EPS:
        raise ValueError(
            f"`tol` must be at least 100 * machine epsilon ({100 * EPS:.1e}), but is {tol:g}."
        )
    return tol


def _checked_arcs(arcs: int | np.ndarray, a: float, b: float, max_nodes: int) -> np.ndarray:
    """The arc boundaries ``arcs`` asks for (a count of uniform arcs, or the boundaries)."""
    if np.ndim(arcs) == 0:
        t_arcs = np.linspace(a, b, _positive_int(arcs, "arcs") + 1)
    else:
        t_arcs = np.asarray(arcs, dtype=float)
        if t_arcs.ndim != 1 or t_arcs.size < 2:
            raise ValueError(
                "`arcs` must be a positive integer or a 1-dimensional array of at least 2 "
                f"arc boundaries, but has shape {t_arcs.shape}."
            )
        if not np.all(np.isfinite(t_arcs)) or np.any(np.diff(t_arcs) <= 0):
            raise ValueError("`arcs` boundaries must be finite and strictly increasing.")
        t_arcs = _check_span(t_arcs, a, b, "arcs")
    if t_arcs.size - 1 > max_nodes:
        raise ValueError(
            f"`arcs` asks for {t_arcs.size - 1} arcs, more than `max_nodes` = {max_nodes}."
        )
    return t_arcs


# --------------------------------------------------------------------------------------------
# Finite differences where no Jacobian is given


def _fd_fun_jac(
    fun: Callable[[np.ndarray, np.ndarray], np.ndarray], scale: np.ndarray
) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """Forward-difference ``df/dy`` of a vectorised ``fun`` (n + 1 calls of ``fun`` per use)."""

    def fun_jac(t: np.ndarray, y: np.ndarray) -> np.ndarray:
        f0 = np.asarray(fun(t, y), dtype=float)
        n, m = y.shape
        # Steps relative to each component's typical size, so tiny costates get steps of their
        # own order rather than sqrt(eps).
        step = np.sqrt(EPS) * np.maximum(np.abs(y), scale[:, None])
        jac = np.empty((n, n, m))
        for j in range(n):
            y_step = y.copy()
            y_step[j] += step[j]
            jac[:, j, :] = (np.asarray(fun(t, y_step), dtype=float) - f0) / (y_step[j] - y[j])
        return jac

    return fun_jac


def _fd_bc_jac(
    bc: Callable[[np.ndarray, np.ndarray], np.ndarray], scale: np.ndarray
) -> Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """Forward-difference ``(dbc/dya, dbc/dyb)``."""

    def bc_jac(ya: np.ndarray, yb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r0 = np.asarray(bc(ya, yb), dtype=float)
        n = ya.size
        jacs = (np.empty((r0.size, n)), np.empty((r0.size, n)))
        for end, out in enumerate(jacs):
            for j in range(n):
                point = [ya.copy(), yb.copy()]
                point[end][j] += np.sqrt(EPS) * max(abs(point[end][j]), scale[j])
                out[:, j] = (np.asarray(bc(*point), dtype=float) - r0) / (
                    point[end][j] - (ya, yb)[end][j]
                )
        return jacs

    return bc_jac

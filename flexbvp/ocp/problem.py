"""The optimal-control problem in numbers: reduced dynamics, control law and the boundary problem.

State ``x = [theta, theta_dot, Phi, Phi_dot]`` (eq. 7, size ``N = 2 (n + r)``), control ``u``
the accelerations of the redundant joints (eq. 11), cost ``F = x^T Q x + u^T R u`` (eq. 13).

At every point the dependent accelerations ``z`` (the other joints and ``Phidd``) solve

    E_z z = -(E_u u + e - [Xdd; 0])                                         (2), (9)

where ``E_z, E_u`` are the columns of ``E`` (``flexbvp.ocp.conditions``) for ``z`` and ``u``.
Pontryagin's conditions (19)-(21) then need one adjoint solve ``E_z^T mu = lambda_z`` per
point (``lambda_z``: the costates of the dependent velocities):

    u = -R^{-1} (lambda_u - E_u^T mu) / 2                                     (21)
    lambda' = -2 Q x - P lambda + G,   G = d/dx [mu^T (E qdd + e)]             (19)

with ``P lambda`` placing the position costates on the velocity slots. Everything here is
batched NumPy over the mesh points; the only SymPy products used are the generated functions.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ..exceptions import SingularReductionError

if TYPE_CHECKING:  # only for annotations: ocp builds on the model, never the other way
    from ..model.arm import Arm

#: ``tip_jets(t) -> (X, X', X'')``, each of shape ``(s, len(t))``.
TipJets = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
#: ``path_jets(s, order=4) -> (X, X', ..., X^(order))``, each of shape ``(s, len(s))``:
#: a tip path in the path parameter, derivatives in ``s`` (``flexbvp.ocp.timing``).
PathJets = Callable[..., tuple[np.ndarray, ...]]

# A dependent-joint block whose condition number passes this is treated as singular: the
# computed accelerations would carry no correct digits.
_SINGULAR_CONDITION = 1e12


def _points_first(a: np.ndarray) -> np.ndarray:
    """(..., m) -> (m, ...): batched linear algebra wants the point axis first (a view; a
    transpose, which on one point costs a fifth of ``np.moveaxis``)."""
    return a.transpose((a.ndim - 1, *range(a.ndim - 1)))


def _generated(function, *arrays_and_params):
    """``function(*arrays, params)`` of the generated code, whose arrays have the point axis
    last; on one point it is called on the points' columns (NumPy scalars then, not arrays of
    one element: ten times faster, the same values to rounding; on the four-link arm 0.14 ms
    against 1.54 ms per call of ``constraint``) and the point axis put back on its array, or
    on each of its tuple of arrays. Integrators call the right-hand side one point at a time:
    the coasting first guess, shooting's arcs."""
    *arrays, params = arrays_and_params
    if arrays[0].ndim != 2 or arrays[0].shape[1] != 1:
        return function(*arrays, params)
    outputs = function(*(a[:, 0] for a in arrays), params)
    if isinstance(outputs, tuple):
        return tuple(np.asarray(out)[..., None] for out in outputs)
    return np.asarray(outputs)[..., None]


def _equal_arrays(a: np.ndarray, b: np.ndarray) -> bool:
    """``np.array_equal(a, b)`` for two arrays of one shape or not: a line search's trial
    points differ from the point before them in almost every entry, their last entry says
    so at once, without comparing and reducing the whole arrays (a fifth of the lookups'
    time on a transcription's meshes)."""
    if a.shape != b.shape:
        return False
    if a.size and not a.flat[-1] == b.flat[-1]:
        return False
    return bool((a == b).all())


def _frozen(index: np.ndarray) -> np.ndarray:
    index.setflags(write=False)
    return index


class _Recent:
    """A function's values at its last two arguments, found again by the arguments' values.

    The solvers evaluate the same points twice: a collocation Newton iteration asks for the
    right-hand side and then its Jacobian at the same nodes and midpoints, and a direct
    transcription the accelerations and then the system they solve at the same nodes. A value
    found here is the one computed before (made read-only, so that no caller can change what
    another gets); the arguments are kept as copies, so a caller's later change of its arrays
    does not make a stale value match. One point (an integrator's calls) is never remembered:
    those points do not repeat. Safe when threads share it: each update replaces the list.
    """

    SIZE = 2

    def __init__(self) -> None:
        self._entries: list[tuple[tuple, object]] = []

    @staticmethod
    def _same(key: tuple, other: tuple) -> bool:
        for a, b in zip(key, other, strict=True):
            if isinstance(a, np.ndarray):
                if not _equal_arrays(a, b):
                    return False
            elif a != b:
                return False
        return True

    def get(self, key: tuple):
        """The value remembered for ``key`` (arrays and numbers), or None."""
        for known, value in self._entries:
            if self._same(key, known):
                return value
        return None

    def put(self, key: tuple, value) -> None:
        """Remember ``value`` (its arrays made read-only) for ``key`` (copied)."""
        for item in value if isinstance(value, tuple) else (value,):
            if isinstance(item, np.ndarray):
                item.setflags(write=False)
        kept = tuple(np.array(a) if isinstance(a, np.ndarray) else a for a in key)
        self._entries = [(kept, value), *self._entries[: self.SIZE - 1]]


class _Optimal(NamedTuple):
    """What :meth:`OptimalControlProblem._optimal` computes at m points (points first where
    the shape says m first)."""

    x: np.ndarray  # states, (N, m)
    lam: np.ndarray  # costates, (N, m)
    e_z: np.ndarray  # the task's Jacobian in the dependent accelerations, (m, k, k)
    e_u: np.ndarray  # ... in the controlled (redundant) accelerations, (m, k, nu)
    mu: np.ndarray  # the constraint's multipliers, (m, k)
    u: np.ndarray  # the optimal control, (m, nu)
    qdd: np.ndarray  # the accelerations of every joint and mode, (m, nq)
    jets: tuple | None = None  # X(s), ..., X^(4)(s) at the points, each (dim, m): a path in s


@dataclass(frozen=True)
class Layout:
    """Where everything sits in ``x``, ``q`` and ``y = [x; lambda]``. The index arrays are
    computed once (every right-hand side uses them) and are read-only.

    With ``timing`` (a tip path in the path parameter ``s``, ``flexbvp.ocp.timing``) the path
    coordinate is one more controlled coordinate after the arm's: ``q = [theta, Phi, s]``,
    ``x = [theta, theta_dot, Phi, Phi_dot, s, s_dot]``, ``u = [u_arm, s_ddot]``. The arm's
    part of every array comes first, so the arm's indices are the same with and without it.
    """

    n: int  # joints
    r: int  # elastic coordinates
    redundant: tuple[int, ...]  # 0-based joints whose accelerations are u
    constraints: int  # K = s + r
    timing: bool = False  # the path coordinate s is a state (a tip path in s)

    @functools.cached_property
    def task_rows(self) -> int:
        """``s``: the task's rows of ``E``, before the elastic ones (cached: every assembly of
        the reduced system asks for it)."""
        return self.constraints - self.r

    @property
    def arm_nq(self) -> int:
        """The arm's coordinates ``[theta, Phi]``: what the generated code takes."""
        return self.n + self.r

    @property
    def arm_N(self) -> int:  # noqa: N802 - the paper's name for the state size
        """The arm's state size ``2 (n + r)``; the path coordinate's ``s, s_dot`` follow it."""
        return 2 * self.arm_nq

    @property
    def nq(self) -> int:
        return self.n + self.r + int(self.timing)

    @property
    def N(self) -> int:  # noqa: N802 - the paper's name for the state size
        return 2 * self.nq

    @property
    def controls(self) -> int:
        """``nu``: the redundant joints' accelerations, and ``s_ddot`` with a timing law."""
        return len(self.redundant) + int(self.timing)

    @property
    def path_index(self) -> int:
        """Index of ``s`` in ``x`` (``s_dot`` is the next); only with ``timing``."""
        if not self.timing:
            raise ValueError("a tip path in t has no path coordinate s")
        return self.arm_N

    @property
    def dependent(self) -> tuple[int, ...]:
        return tuple(j for j in range(self.n) if j not in self.redundant)

    @functools.cached_property
    def z_columns(self) -> np.ndarray:
        """Columns of ``qdd`` solved for: the dependent joints, then every elastic coordinate."""
        return _frozen(np.array(self.dependent + tuple(range(self.n, self.arm_nq)), dtype=int))

    @functools.cached_property
    def u_columns(self) -> np.ndarray:
        """Columns of ``qdd`` that are the control: the redundant joints (then ``s``)."""
        path = (self.arm_nq,) if self.timing else ()
        return _frozen(np.array(self.redundant + path, dtype=int))

    @functools.cached_property
    def position_index(self) -> np.ndarray:
        """Entries of ``x`` that hold ``q = [theta, Phi]`` (then ``s``)."""
        n, r = self.n, self.r
        path = [self.arm_N] if self.timing else []
        return _frozen(np.concatenate([np.arange(n), 2 * n + np.arange(r), path]).astype(int))

    @functools.cached_property
    def velocity_index(self) -> np.ndarray:
        """Entries of ``x`` that hold ``qd = [theta_dot, Phi_dot]`` (then ``s_dot``)."""
        n, r = self.n, self.r
        path = [self.arm_N + 1] if self.timing else []
        return _frozen(
            np.concatenate([n + np.arange(n), 2 * n + r + np.arange(r), path]).astype(int)
        )

    @property
    def state_blocks(self) -> dict[str, slice]:
        """The four blocks of ``x`` by name: ``theta, theta_dot, phi, phi_dot`` (docs/model.md),
        and ``s, s_dot`` with a timing law.

        The same slices select the matching costates in ``lambda = y[N:]``.
        """
        n, r = self.n, self.r
        blocks = {
            "theta": slice(0, n),
            "theta_dot": slice(n, 2 * n),
            "phi": slice(2 * n, 2 * n + r),
            "phi_dot": slice(2 * n + r, 2 * n + 2 * r),
        }
        if self.timing:
            blocks["s"] = slice(self.arm_N, self.arm_N + 1)
            blocks["s_dot"] = slice(self.arm_N + 1, self.arm_N + 2)
        return blocks

    def state_parts(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """``x`` (or ``lambda``) of shape ``(N, ...)`` split into its four named blocks."""
        return {name: x[block] for name, block in self.state_blocks.items()}


def reduced_system(
    layout: Layout,
    arm_matrix: np.ndarray,
    arm_offset: np.ndarray,
    *,
    tip_acceleration: np.ndarray | None = None,
    path: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``E`` and ``offset`` of the reduced system ``E qdd + offset = 0`` (eqs. (2), (9)), with
    the point axes last, in the dtype of the arm's terms.

    ``arm_matrix`` (K, arm_nq, ...) and ``arm_offset`` (K, ...) are the arm's rows ``[J_task;
    M_21 M_22]`` and ``[Jdot qd; d_2]`` (``flexbvp.ocp.conditions``): the generated
    ``constraint`` in double, or their long-double twins assembled from the generated
    ``extended_dynamics`` and ``extended_kinematics_<tip>`` (``flexbvp.ocp.limits``). This is
    the one place where the task's terms join them, so both precisions solve the same system:

    - on a path in t, ``tip_acceleration`` ``X''(t)`` (s, ...) or what broadcasts to it:
      ``offset = e - [X''(t); 0]`` and ``E`` the arm's own array;
    - on a path in s, ``path = (X'(s), X''(s), s_dot)``: the task rows read ``J qdd + Jdot qd
      - X'(s) s_ddot - X''(s) s_dot^2 = 0``, so ``E`` gains the column ``[-X'(s); 0]`` of the
      control ``s_ddot`` and ``offset = e - [X''(s) s_dot^2; 0]``.

    The trailing axes are any (one point's arrays have none), and the path's terms are formed
    in their own (double) precision before they join the arm's.
    """
    k = layout.task_rows
    offset = arm_offset.copy()
    if path is None:
        offset[:k] -= tip_acceleration  # broadcast over the points (one time for many states)
        return arm_matrix, offset
    X1, X2, s_dot = path
    E = np.zeros((layout.constraints, layout.nq, *arm_matrix.shape[2:]), dtype=arm_matrix.dtype)
    E[:, : layout.arm_nq] = arm_matrix
    E[:k, layout.arm_nq] = -X1
    offset[:k] -= X2 * s_dot**2
    return E, offset


#: How many meshes' path accelerations ``OptimalControlProblem`` remembers (all forgotten
#: when full): a collocation iteration evaluates on two (nodes, midpoints), its residual check on a
#: third, the Jacobi sweep and the cost quadrature on others.
_REMEMBERED_MESHES = 8


class OptimalControlProblem:
    """Reduced dynamics and necessary conditions of one planning problem.

    Parameters
    ----------
    arm : flexbvp.model.arm.Arm
    module : module
        The generated optimal-control functions for this arm and task shape.
    tip_jets : callable
        ``tip_jets(t) -> (X, Xd, Xdd)``, each of shape ``(s, len(t))``.
    redundant : sequence of int
        0-based indices of the redundant joints.
    Q : ndarray, shape (N, N)
    R : ndarray, shape (nu, nu)
        Symmetric positive definite.
    x0 : ndarray, shape (N,)
    t_final : float
    final : dict, optional
        ``{index in x: value}`` of state components fixed at ``t_final``; their costates are
        free there instead of zero (eq. 23 of the paper; docs/solver.md).
    path_jets : callable, optional
        A tip path in the path parameter ``s`` instead of ``t``: ``path_jets(s, order=4) ->
        (X, X', ..., X^(4))``. The path coordinate then joins the state and its acceleration
        the control (``Layout.timing``; ``tip_jets`` is not used and may be None), ``Q``, ``R``
        and ``x0`` have the augmented sizes, and the problem is autonomous. Built by
        :func:`flexbvp.ocp.timing.timing_law_problem`.
    """

    def __init__(
        self,
        arm: Arm,
        module: ModuleType,
        tip_jets: TipJets,
        redundant: Sequence[int],
        Q: ArrayLike,
        R: ArrayLike,
        x0: ArrayLike,
        t_final: float,
        final: dict[int, float] | None = None,
        *,
        path_jets: PathJets | None = None,
    ) -> None:
        self.arm = arm
        self.module = module
        self.tip_jets = tip_jets
        self.path_jets = path_jets
        self._tip_accelerations: dict[bytes, np.ndarray] = {}
        self._recent_systems = _Recent()
        self._recent_optimal = _Recent()
        self._recent_accelerations = _Recent()
        jets = tip_jets if path_jets is None else path_jets
        s = np.asarray(jets(np.zeros(1))[0]).shape[0]
        self.layout = Layout(
            arm.num_joints,
            arm.num_elastic,
            tuple(int(j) for j in redundant),
            s + arm.num_elastic,
            timing=path_jets is not None,
        )
        self.num_task = s
        self.Q = np.asarray(Q, dtype=float)
        self.R = np.asarray(R, dtype=float)
        self.R_inverse = np.linalg.inv(self.R)
        self.x0 = np.asarray(x0, dtype=float)
        self.t_final = float(t_final)
        self.final = dict(final or {})
        N = self.layout.N
        if self.Q.shape != (N, N):
            raise ValueError(
                f"Q is expected to have shape ({N}, {N}), but actually has {self.Q.shape}."
            )
        nu = self.layout.controls
        if self.R.shape != (nu, nu):
            raise ValueError(
                f"R is expected to have shape ({nu}, {nu}), but actually has {self.R.shape}."
            )
        if self.x0.shape != (N,):
            raise ValueError(
                f"x0 is expected to have shape ({N},), but actually has {self.x0.shape}."
            )

    # pieces ---------------------------------------------------------------------------------
    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The arm's ``q, qd`` from ``x`` of shape (N, m) (without ``s, s_dot`` on a path in
        s: what the arm's functions take)."""
        lay = self.layout
        if lay.timing:
            return x[lay.position_index[:-1]], x[lay.velocity_index[:-1]]
        return x[lay.position_index], x[lay.velocity_index]

    def _system_and_jets(self, t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, ...]:
        """:meth:`_system` and the path's jets ``X(s), ..., X^(4)(s)`` at the points (None for
        a path in t)."""
        if self.layout.timing:
            return self._timing_system(x)
        return (*self._system(t, x), None)

    def _system(self, t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, ...]:
        """``E, E_z, E_u`` (points first) and the right-hand side offset ``e - [Xdd; 0]``,
        read-only when they were computed for more than one point (:class:`_Recent`)."""
        if self.layout.timing:
            return self._timing_system(x)[:4]
        if x.shape[1] == 1:
            return self._computed_system(t, x)
        key = (np.asarray(t, dtype=float), x)
        system = self._recent_systems.get(key)
        if system is None:
            system = self._computed_system(t, x)
            self._recent_systems.put(key, system)
        return system

    def _computed_system(self, t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, ...]:
        lay = self.layout
        q, qd = self.split(x)
        E, e = _generated(self.module.constraint, q, qd, self.arm.params)
        E, offset = reduced_system(lay, E, e, tip_acceleration=self._tip_acceleration(t))
        E = _points_first(E)
        return E, E[:, :, lay.z_columns], E[:, :, lay.u_columns], _points_first(offset)

    def _tip_acceleration(self, t) -> np.ndarray:
        """``X''(t)``, shape (s, m), remembered for the last few meshes: a collocation solve
        evaluates the right-hand side on the same nodes and midpoints in every Newton
        iteration, and the path's expression tree was a third of the time of ``_system`` on
        problem 1."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        key = t.tobytes()
        xdd = self._tip_accelerations.get(key)
        if xdd is None:
            xdd = self.tip_jets(t)[2]
            xdd.setflags(write=False)
            if len(self._tip_accelerations) >= _REMEMBERED_MESHES:
                self._tip_accelerations.clear()  # one step, safe when threads share the problem
            self._tip_accelerations[key] = xdd
        return xdd

    def _timing_system(self, x: np.ndarray) -> tuple[np.ndarray, ...]:
        """:meth:`_system_and_jets` on a path in s: the path's column ``[-X'(s); 0]`` and term
        ``-[X''(s) s_dot^2; 0]`` join the arm's system (:func:`reduced_system`); nothing
        depends on t."""
        lay = self.layout
        q, qd = self.split(x)
        E, e = _generated(self.module.constraint, q, qd, self.arm.params)
        s, s_dot = x[lay.path_index], x[lay.path_index + 1]
        jets = tuple(np.asarray(a, dtype=float) for a in self.path_jets(s, order=4))
        E, offset = reduced_system(lay, E, e, path=(jets[1], jets[2], s_dot))
        E = _points_first(E)
        return E, E[:, :, lay.z_columns], E[:, :, lay.u_columns], _points_first(offset), jets

    def _gradient(self, x, qdd, mu, jets) -> np.ndarray:
        """``G = d/dx [mu^T (E qdd + e)]`` at fixed ``qdd, mu`` (points last); on a path in s
        with the path's terms, ``d/d(s, s_dot)`` of ``-mu_task^T (X'(s) s_ddot + X''(s)
        s_dot^2)`` (``X'''`` enters here)."""
        lay = self.layout
        if not lay.timing:
            return _generated(self.module.gradient, x, qdd, mu, self.arm.params)
        N_arm, k = lay.arm_N, self.num_task
        G = np.zeros((lay.N, x.shape[1]))
        G[:N_arm] = _generated(
            self.module.gradient, x[:N_arm], qdd[: lay.arm_nq], mu, self.arm.params
        )
        v, s_dot, mu_task = qdd[lay.arm_nq], x[N_arm + 1], mu[:k]
        G[N_arm] = -np.sum(mu_task * (jets[2] * v + jets[3] * s_dot**2), axis=0)
        G[N_arm + 1] = -2.0 * np.sum(mu_task * jets[2], axis=0) * s_dot
        return G

    def _hessian(self, x, qdd, mu, jets) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The generated ``hessian`` ``(Hmx, Hqx, Hxx)`` (conditions.py), points first; on a
        path in s with the path's rows and columns (``X'''`` and ``X''''`` enter here)."""
        lay = self.layout
        if not lay.timing:
            return tuple(
                _points_first(a)
                for a in _generated(self.module.hessian, x, qdd, mu, self.arm.params)
            )
        N_arm, nq_arm, k, m = lay.arm_N, lay.arm_nq, self.num_task, x.shape[1]
        h_mx_arm, h_qx_arm, h_xx_arm = _generated(
            self.module.hessian, x[:N_arm], qdd[:nq_arm], mu, self.arm.params
        )
        v, s_dot, mu_task = qdd[nq_arm], x[N_arm + 1], mu[:k]
        X2, X3, X4 = jets[2:5]
        h_mx = np.zeros((lay.constraints, lay.N, m))
        h_mx[:, :N_arm] = h_mx_arm
        h_mx[:k, N_arm] = -(X2 * v + X3 * s_dot**2)
        h_mx[:k, N_arm + 1] = -2.0 * X2 * s_dot
        h_qx = np.zeros((lay.nq, lay.N, m))
        h_qx[:nq_arm, :N_arm] = h_qx_arm
        # the control s_ddot's row of E^T mu is -X'(s)^T mu_task
        h_qx[nq_arm, N_arm] = -np.sum(X2 * mu_task, axis=0)
        h_xx = np.zeros((lay.N, lay.N, m))
        h_xx[:N_arm, :N_arm] = h_xx_arm
        h_xx[N_arm, N_arm] = -np.sum(mu_task * (X3 * v + X4 * s_dot**2), axis=0)
        cross = -2.0 * np.sum(mu_task * X3, axis=0) * s_dot
        h_xx[N_arm, N_arm + 1] = h_xx[N_arm + 1, N_arm] = cross
        h_xx[N_arm + 1, N_arm + 1] = -2.0 * np.sum(mu_task * X2, axis=0)
        return _points_first(h_mx), _points_first(h_qx), _points_first(h_xx)

    def _check_regular(self, t: np.ndarray, e_z: np.ndarray, x: np.ndarray | None = None) -> None:
        """Raise SingularReductionError where ``E_z`` is singular, naming the first time (on a
        path in s, the path parameter ``s`` of the states ``x``: an autonomous problem's ``t``
        is not the time)."""
        where = "t"
        if self.layout.timing and x is not None:
            t, where = x[self.layout.path_index], "s"
        # the cheap test first; the condition number only where the determinant looks bad
        # a failed iterate may hold non-finite values: they pass through as NaN (the callers
        # report a trajectory that cannot be evaluated), without a floating-point warning here
        with np.errstate(invalid="ignore", over="ignore"):
            determinant = np.abs(np.linalg.det(e_z))
            # the rows' norms as np.linalg.norm(e_z, axis=2) computes them, without its checks
            scale = np.prod(np.sqrt(np.add.reduce(e_z * e_z, axis=2)), axis=1)
        suspicious = determinant <= 1e-10 * scale
        if np.any(suspicious):
            condition = np.linalg.cond(e_z[suspicious])
            bad = condition > _SINGULAR_CONDITION
            if np.any(bad) or not np.all(np.isfinite(condition)):
                times = np.broadcast_to(np.atleast_1d(t), (e_z.shape[0],))[suspicious]
                first = float(np.min(times[bad | ~np.isfinite(condition)]))
                at = f"t = {first:.6g} s" if where == "t" else f"s = {first:.6g} of the path"
                raise SingularReductionError(
                    f"the dependent joints cannot follow the task at {at}: the "
                    "acceleration system is singular (the path leaves the workspace or the arm "
                    "is at a singular configuration)",
                    time=first,
                )

    def singular_crossing(self, t: np.ndarray, x: np.ndarray) -> float | None:
        """The first time at which the states ``x`` (N, m) on ``t`` pass through a configuration
        where the dependent joints cannot follow the task, or None.

        ``det E_z`` is continuous along a continuous motion, so where it changes sign between
        two nodes it vanished between them (linearly interpolated here), even when no node is
        near it: a trajectory on a coarse mesh (a direct transcription's) can step over the
        singular configuration, which the reduced dynamics (eq. 9) cannot pass.
        """
        _, e_z, _, _ = self._system(t, x)
        with np.errstate(invalid="ignore", over="ignore"):
            determinant = np.linalg.det(e_z)
        sign = np.sign(determinant)
        changes = np.flatnonzero(sign[:-1] * sign[1:] < 0)
        if changes.size == 0:
            return None
        k = int(changes[0])
        before, after = determinant[k], determinant[k + 1]
        return float(t[k] + (t[k + 1] - t[k]) * before / (before - after))

    def accelerations(self, t: np.ndarray, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``qdd`` for given ``u``: the forward reduced dynamics, shape (nq, m).

        Remembered for the last two meshes of points (:class:`_Recent`): a direct
        transcription's SQP asks for them at a trial point of its line search, then for the
        constraint Jacobian at the point it accepted, then for the curvature there."""
        x = np.atleast_2d(np.asarray(x, dtype=float).T).T
        u = np.atleast_2d(np.asarray(u, dtype=float).T).T
        if x.shape[1] == 1:
            if self.layout.timing:
                return self._computed_accelerations(t, x, u)
            return self._point_accelerations(t, x, u)
        key = (np.asarray(t, dtype=float), x, u)
        qdd = self._recent_accelerations.get(key)
        if qdd is None:
            qdd = self._computed_accelerations(t, x, u)
            self._recent_accelerations.put(key, qdd)
        return qdd.copy()  # the caller's own array: callers place it into theirs or change it

    def _computed_accelerations(self, t: np.ndarray, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        _, e_z, e_u, offset = self._system(t, x)
        self._check_regular(t, e_z, x)
        u_pts = _points_first(u)
        z = np.linalg.solve(e_z, -(np.einsum("mku,mu->mk", e_u, u_pts) + offset)[..., None])[..., 0]
        lay = self.layout
        qdd = np.empty((x.shape[1], lay.nq))
        qdd[:, lay.u_columns] = u_pts
        qdd[:, lay.z_columns] = z
        return qdd.T

    def _point_accelerations(self, t, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """:meth:`_computed_accelerations` at one point (``x`` (N, 1), ``u`` (nu, 1)) of a path
        in t: the same arithmetic on the point's own vectors and matrices, without the batched
        path's layers (the recent meshes, the point axis put first and taken off again, the
        tip acceleration's cache), which cost five times the arithmetic here. An integrator
        calls it point by point: the coasting first guess, several hundred times a solve."""
        lay = self.layout
        q, qd = x[lay.position_index, 0], x[lay.velocity_index, 0]
        E, e = self.module.constraint(q, qd, self.arm.params)
        xdd = self.tip_jets(np.atleast_1d(np.asarray(t, dtype=float)))[2][:, 0]
        E, offset = reduced_system(lay, E, e, tip_acceleration=xdd)
        e_z, e_u = E[:, lay.z_columns], E[:, lay.u_columns]
        with np.errstate(invalid="ignore", over="ignore"):
            determinant = abs(np.linalg.det(e_z))
            scale = np.prod(np.sqrt(np.add.reduce(e_z * e_z, axis=1)))
        if not determinant > 1e-10 * scale:  # suspicious, or not finite: the batched test
            self._check_regular(t, e_z[None], x)
        z = np.linalg.solve(e_z, -(np.einsum("ku,u->k", e_u, u[:, 0]) + offset))
        qdd = np.empty((lay.nq, 1))
        qdd[lay.u_columns, 0] = u[:, 0]
        qdd[lay.z_columns, 0] = z
        return qdd

    def state_derivative(self, t: np.ndarray, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``f(t, x, u)`` of eq. (8), shape (N, m)."""
        x = np.atleast_2d(np.asarray(x, dtype=float).T).T
        qdd = self.accelerations(t, x, u)
        lay = self.layout
        xdot = np.empty_like(x)
        xdot[lay.position_index] = x[lay.velocity_index]
        xdot[lay.velocity_index] = qdd
        return xdot

    def _optimal(self, t: np.ndarray, y: np.ndarray, R_scale: float) -> _Optimal:
        """Control, accelerations and adjoint at the points of ``y`` (points first)."""
        lay = self.layout
        N = lay.N
        x, lam = y[:N], y[N:]
        E, e_z, e_u, offset, jets = self._system_and_jets(t, x)
        self._check_regular(t, e_z, x)
        lam_vel = _points_first(lam[lay.velocity_index])
        lam_z = lam_vel[:, lay.z_columns]
        lam_u = lam_vel[:, lay.u_columns]
        mu = np.linalg.solve(np.swapaxes(e_z, 1, 2), lam_z[..., None])[..., 0]
        r_inv = self.R_inverse / R_scale
        u = -0.5 * (lam_u - np.einsum("mku,mk->mu", e_u, mu)) @ r_inv.T
        z = np.linalg.solve(e_z, -(np.einsum("mku,mu->mk", e_u, u) + offset)[..., None])[..., 0]
        qdd = np.empty((x.shape[1], lay.nq))
        qdd[:, lay.u_columns] = u
        qdd[:, lay.z_columns] = z
        return _Optimal(x, lam, e_z, e_u, mu, u, qdd, jets)

    def control(self, t: np.ndarray, y: np.ndarray, R_scale: float = 1.0) -> np.ndarray:
        """The optimal control of eq. (21) along ``y`` of shape (2N, m) -> (nu, m)."""
        return self._optimal(t, y, R_scale).u.T

    # the boundary-value problem ---------------------------------------------------------------
    def _remembered_optimal(self, t: np.ndarray, y: np.ndarray, R_scale: float) -> _Optimal:
        """:meth:`_optimal`, remembered for the last two meshes (:class:`_Recent`): a Newton
        iteration of collocation asks for :meth:`rhs_jacobian` where it asked for :meth:`rhs`."""
        if y.shape[1] == 1:
            return self._optimal(t, y, R_scale)
        key = (np.asarray(t, dtype=float), y, float(R_scale))
        optimal = self._recent_optimal.get(key)
        if optimal is None:
            optimal = self._optimal(t, y, R_scale)
            # x and lambda are views of the caller's y, which it may change: copies kept
            optimal = optimal._replace(x=optimal.x.copy(), lam=optimal.lam.copy())
            self._recent_optimal.put(key, tuple(optimal))
            return optimal
        return _Optimal(*optimal)

    def rhs(self, t: np.ndarray, y: np.ndarray, R_scale: float = 1.0) -> np.ndarray:
        """``y' = [f(t, x, u*); -dH/dx]`` for ``y = [x; lambda]`` of shape (2N, m)."""
        lay = self.layout
        x, lam, _, _, mu, _, qdd, jets = self._remembered_optimal(t, y, R_scale)
        G = self._gradient(x, qdd.T, mu.T, jets)
        out = np.empty_like(y)
        N = lay.N
        out[lay.position_index] = x[lay.velocity_index]
        out[lay.velocity_index] = qdd.T
        lam_dot = -2.0 * self.Q @ x + G
        lam_dot[lay.velocity_index] -= lam[lay.position_index]
        out[N:] = lam_dot
        return out

    def rhs_jacobian(self, t: np.ndarray, y: np.ndarray, R_scale: float = 1.0) -> np.ndarray:
        """``d y' / d y``, shape (2N, 2N, m), by implicit differentiation (module docstring)."""
        lay = self.layout
        N, nq = lay.N, lay.nq
        m = y.shape[1]
        x, lam, e_z, e_u, mu, u, qdd, jets = self._remembered_optimal(t, y, R_scale)
        h_mx, h_qx, h_xx = self._hessian(x, qdd.T, mu.T, jets)
        zc, uc = lay.z_columns, lay.u_columns
        e_z_t = np.swapaxes(e_z, 1, 2)
        r_inv = self.R_inverse / R_scale

        # d mu: E_z^T mu = lambda_z; in x and in lambda by one batched solve (one factorization
        # of each E_z^T for both right-hand sides)
        select_z = np.zeros((zc.size, N))
        select_z[np.arange(zc.size), lay.velocity_index[zc]] = 1.0
        sides = np.empty((m, zc.size, 2 * N))
        sides[:, :, :N] = -h_qx[:, zc, :]
        sides[:, :, N:] = select_z
        dmu = np.linalg.solve(e_z_t, sides)
        dmu_dx, dmu_dl = dmu[:, :, :N], dmu[:, :, N:]
        # d u from (21)
        select_u = np.zeros((uc.size, N))
        select_u[np.arange(uc.size), lay.velocity_index[uc]] = 1.0
        e_u_t = np.swapaxes(e_u, 1, 2)
        du_dx = 0.5 * np.einsum("uv,mvn->mun", r_inv, h_qx[:, uc, :] + e_u_t @ dmu_dx)
        du_dl = -0.5 * np.einsum("uv,mvn->mun", r_inv, select_u[None] - e_u_t @ dmu_dl)
        # d z from E_z z + E_u u + e = 0, both derivatives by one batched solve
        sides = np.empty((m, zc.size, 2 * N))
        sides[:, :, :N] = -(h_mx + e_u @ du_dx)
        sides[:, :, N:] = -(e_u @ du_dl)
        dz = np.linalg.solve(e_z, sides)
        dqdd_dx = np.empty((m, nq, N))
        dqdd_dl = np.empty((m, nq, N))
        dqdd_dx[:, uc], dqdd_dx[:, zc] = du_dx, dz[:, :, :N]
        dqdd_dl[:, uc], dqdd_dl[:, zc] = du_dl, dz[:, :, N:]

        jac = np.zeros((m, 2 * N, 2 * N))
        # row by row (basic slices): a fancy-indexed assignment over every point takes as long
        # as one of the solves above
        for row, (position, velocity) in enumerate(
            zip(lay.position_index, lay.velocity_index, strict=True)
        ):
            jac[:, position, velocity] = 1.0
            jac[:, velocity, :N] = dqdd_dx[:, row]
            jac[:, velocity, N:] = dqdd_dl[:, row]
        h_qx_t = np.swapaxes(h_qx, 1, 2)
        h_mx_t = np.swapaxes(h_mx, 1, 2)
        jac[:, N:, :N] = -2.0 * self.Q + h_xx + h_qx_t @ dqdd_dx + h_mx_t @ dmu_dx
        jac[:, N:, N:] = h_qx_t @ dqdd_dl + h_mx_t @ dmu_dl
        for position, velocity in zip(lay.position_index, lay.velocity_index, strict=True):
            jac[:, N + velocity, N + position] -= 1.0
        return np.moveaxis(jac, 0, -1)

    def bc(self, ya: np.ndarray, yb: np.ndarray) -> np.ndarray:
        """``x(0) = x0``; at ``tf`` either ``lambda_k = 0`` or, where fixed, ``x_k = value``
        (eq. 23)."""
        N = self.layout.N
        end = yb[N:].copy()
        for k, value in self.final.items():
            end[k] = yb[k] - value
        return np.concatenate([ya[:N] - self.x0, end])

    def bc_jacobian(self, ya: np.ndarray, yb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        N = self.layout.N
        dya = np.zeros((2 * N, 2 * N))
        dyb = np.zeros((2 * N, 2 * N))
        dya[np.arange(N), np.arange(N)] = 1.0
        dyb[N + np.arange(N), N + np.arange(N)] = 1.0
        for k in self.final:
            dyb[N + k, N + k] = 0.0
            dyb[N + k, k] = 1.0
        return dya, dyb

    def running_cost(
        self, t: np.ndarray, y: np.ndarray, R_scale: float = 1.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """``x^T Q x`` and ``u^T R u`` along ``y``, each shape (m,)."""
        N = self.layout.N
        x = y[:N]
        u = self.control(t, y, R_scale)
        return np.einsum("im,ij,jm->m", x, self.Q, x), np.einsum(
            "im,ij,jm->m", u, R_scale * self.R, u
        )

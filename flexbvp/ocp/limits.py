"""The arm's optimal-control problem with limits: smoothed by barriers in the running cost.

Each limit of ``problem.limits`` (docs/problem-file.md, "limits") adds a term to the running
cost, weighted by ``eps * cost_scale`` (``cost_scale``: the unconstrained optimum's cost per
second, so that ``eps`` is dimensionless and its error law the same on every problem;
docs/solver.md, "Limits and free final time: the design"):

- **torque** ``lo <= tau_j <= hi`` (a mixed constraint) and **acceleration** ``lo <= u_i <= hi``
  (a box on the control): the logarithmic barrier ``b(s) = -ln((s - lo) / w) - ln((hi - s) / w)``
  (``w`` the limit's size, ``flexbvp.solvers.constraints``). At a given state the accelerations
  are affine in ``u``, ``qdd(u) = P_u u + p0``, so are the torques ``tau = M_1 qdd + d_1 = A u +
  tau0``; the control law is the pointwise minimiser of the strictly convex

      u^T R u + g^T u + eps sum b(A u + tau0) (+ the box's barrier),   g = P_u^T lambda_vel,

  a scalar root for one redundant joint (``affine_barrier_control``), a damped Newton
  iteration for a control of several components, the path's ``s_ddot`` included
  (``affine_barrier_control_vector``). With the torques'
  multipliers ``nu_j = eps b'(tau_j)`` the adjoint of the task's constraint becomes
  ``E_z^T mu = (lambda_vel + M_1^T nu)_z`` and, by the envelope theorem, the costate equation
  ``lambda' = -2 Q x - P lambda + G(mu) - d/dx [nu^T tau(x, qdd)]`` at fixed ``qdd, nu`` (the
  generated ``torque_gradient``, ``flexbvp.ocp.conditions``): each ``eps`` is the exact minimum
  principle of a perturbed problem.
- **joint_angle, joint_velocity, tip_deflection** (pure state constraints, each linear in ``x``:
  ``s = c^T x``): the interior penalty ``w / (s - lo) + w / (hi - s)``, continued by its
  Taylor polynomial where the margin falls below ``eps`` of the size, so that a warm start
  outside the limit is still an iterate (``extended_inverse_penalty``); its gradient and
  Hessian in ``x`` are closed forms.

The BVP Jacobian is exact: with control limits by implicit differentiation of the pointwise
conditions in ``(qdd, mu, nu)`` (:meth:`LimitedProblem._control_limits_jacobian`, with the
generated ``torque_hessian``), with state limits the penalty's Hessian added.

The cost reported is the problem's own, ``x^T Q x + u^T R u`` at the law's ``u``
(:meth:`LimitedProblem.running_cost`); the barriers' share is :meth:`LimitedProblem.barrier_cost`.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass, replace
from types import ModuleType
from typing import NamedTuple

import numpy as np

from ..exceptions import ConfigError
from ..solvers.affine_barrier import affine_barrier_control_vector
from ..solvers.constraints import (
    ControlBox,
    affine_barrier_control,
    box_control,
    extended_inverse_penalty,
    log_barrier,
)
from .generated_code import limits_module
from .problem import OptimalControlProblem, _generated, _points_first, reduced_system

#: The kinds whose limit acts on the control law (at a given state).
CONTROL_KINDS = ("torque", "acceleration")
#: The kinds that are pure state constraints.
STATE_KINDS = ("joint_angle", "joint_velocity", "tip_deflection")
#: The state limit every problem on a tip path in s has: ``s_dot >= 0`` (not a field of the
#: problem file's ``limits:``; flexbvp.ocp.timing).
PATH_SPEED = "path_speed"
#: The most the pole of the path speed's penalty sits below 0, in parts of its size: half the
#: tolerance a plan may leave a state limit by (flexbvp.search.limited.STATE_TOLERANCE).
PATH_SPEED_SLACK_MAX = 5e-5


#: The rows of a tip's position that each task coordinate is (flexbvp.ocp.conditions).
_TIP_ROWS = {"x": 0, "y": 1}
#: A torque's gap below this part of its limit's size is formed in long double
#: (LimitedProblem._law): the double form's round-off ``dc`` (``~ 1e-16`` of the torque's
#: terms) is a relative error ``dc / gap`` of the multiplier ``nu = w / gap``: above this gap
#: ``~1e-11`` at most on problem 1's elbow, of a multiplier that is itself small there, so its
#: share of the costates' right-hand side is far below any residual test.
_EXTENDED_GAP = 1e-2
#: Refinement steps of a long-double solve: each gains the digits of a double solve
#: (``1 / (cond eps)``), so two reach long double's round-off on any system a solve accepts.
_REFINEMENTS = 2


def _refined_solve(
    a: np.ndarray, b: np.ndarray, guess: np.ndarray, inverse: np.ndarray | None = None
) -> np.ndarray:
    """``a^-1 b`` in long double (``a`` (m, k, k), ``b`` (m, k, j)) from the double ``guess``:
    iterative refinement, the residual formed in long double and each correction in double
    by ``inverse``, the double ``a^-1`` (computed here when not given). LAPACK has no
    long-double solve, and the correction need carry only the residual's few leading digits
    (Higham, *Accuracy and Stability of Numerical Algorithms*, 2002, ch. 12: with a computed
    inverse each step still gains the digits of a double solve, ``1 / (cond eps)``)."""
    if inverse is None:
        inverse = np.linalg.inv(a.astype(float))
    x = guess.astype(np.longdouble)
    for _ in range(_REFINEMENTS):
        residual = (b - a @ x).astype(float)
        x = x + inverse @ residual
    return x


def _affine_accelerations(
    layout, e_z: np.ndarray, e_u: np.ndarray, offset: np.ndarray, refine_from=None
) -> tuple[np.ndarray, np.ndarray]:
    """``qdd(u) = P u + p0`` at each point of the reduced system ``E qdd + offset = 0``
    (points first): ``P`` (m, nq, nu) has the identity in the controls' columns and ``-E_z^-1
    E_u`` in the dependent ones, ``p0`` (m, nq) zero and ``-E_z^-1 offset``, in the system's
    dtype. Solved by LAPACK in double; given ``refine_from``, the double ``(P, p0)`` at the
    same points, in long double by refinement from them (:func:`_refined_solve`, one inverse
    of ``E_z`` for both)."""
    zc, uc = layout.z_columns, layout.u_columns
    # the dependent accelerations z = -(E_z^-1 E_u) u - E_z^-1 offset
    if refine_from is None:
        z_slope = np.linalg.solve(e_z, e_u)
        z_offset = np.linalg.solve(e_z, offset[..., None])[..., 0]
    else:
        P_double, p0_double = refine_from
        inverse = np.linalg.inv(e_z.astype(float))
        z_slope = _refined_solve(e_z, e_u, -P_double[:, zc], inverse)
        z_offset = _refined_solve(e_z, offset[..., None], -p0_double[:, zc, None], inverse)
        z_offset = z_offset[..., 0]
    m = e_z.shape[0]
    P = np.zeros((m, layout.nq, uc.size), dtype=z_slope.dtype)
    P[:, uc, np.arange(uc.size)] = 1.0
    P[:, zc] = -z_slope
    p0 = np.zeros((m, layout.nq), dtype=z_offset.dtype)
    p0[:, zc] = -z_offset
    return P, p0


def _torque_form(
    layout, mass: np.ndarray, forcing: np.ndarray, joints, P: np.ndarray, p0: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The torques of ``joints``, ``tau = M_1 qdd + d_1``, affine in the control by ``qdd =
    P u + p0``: ``M_1`` (m, T, nq), ``A = M_1 P`` (m, T, nu) and ``c = M_1 p0 + d_1`` (m, T),
    points first, from the arm's ``M`` (arm_nq, arm_nq, m) and ``d`` (arm_nq, m), points last
    as generated, in their dtype. ``M_1``'s column of ``s_ddot`` (a path in s) is zero: the
    path coordinate moves no torque itself."""
    M1 = np.zeros((P.shape[0], len(joints), layout.nq), dtype=mass.dtype)
    M1[:, :, : layout.arm_nq] = _points_first(mass)[:, joints, :]
    A = M1 @ P
    c = np.einsum("mtq,mq->mt", M1, p0) + _points_first(forcing)[:, joints]
    return M1, A, c


@dataclass(frozen=True, eq=False)  # one item is one limit: compared and hashed by identity
class LimitItem:
    """One bounded item: ``lower <= value <= upper`` (``-inf``/``inf`` for an open side).

    ``index`` is the item's 0-based place in its kind (a joint, a redundant joint, a flexible
    link); ``row`` (state limits) is ``c`` with ``value = c^T x``; ``size`` the limit's scale
    (half the interval, or the one finite bound's magnitude), which makes the barrier and the
    penalty dimensionless.
    """

    kind: str
    index: int
    lower: float
    upper: float
    size: float
    row: np.ndarray | None = None

    @property
    def label(self) -> str:
        """The limit as ``solver.homotopy`` names it (0-based): ``limits.torque.0``."""
        return f"limits.{self.kind}.{self.index}"

    def widened(self, factor: float) -> LimitItem:
        """The limit moved outwards by ``(factor - 1) size`` on each finite side."""
        extra = (float(factor) - 1.0) * self.size
        return replace(self, lower=self.lower - extra, upper=self.upper + extra)

    def excess(self, values: np.ndarray) -> float:
        """How far ``values`` go beyond the limit (negative: the margin left)."""
        values = np.asarray(values, dtype=float)
        return float(max(np.max(values - self.upper), np.max(self.lower - values)))


def resolve_limits(limits, arm, layout) -> tuple[LimitItem, ...]:
    """The bounded items of ``limits`` (a :class:`flexbvp.config.schema.Limits`) on this arm.

    Raises ConfigError for an item that does not exist (a joint beyond the arm's, ...).
    """
    n, N = layout.n, layout.N
    flexible = arm.tip_deflection_rows()
    counts = {
        "torque": n,
        "joint_velocity": n,
        "joint_angle": n,
        "acceleration": len(layout.redundant),
        "tip_deflection": flexible.shape[0],
    }
    items, errors = [], []
    for kind in (*CONTROL_KINDS, *STATE_KINDS):
        bounds = getattr(limits, kind) or ()
        if len(bounds) > counts[kind]:
            errors.append(
                f"limits.{kind}: {len(bounds)} items given, but the arm has {counts[kind]}"
            )
            continue
        for index, lower, upper in limits.intervals(kind):
            finite = [abs(v) for v in (lower, upper) if np.isfinite(v)]
            if not finite:
                continue
            if not lower < upper:
                errors.append(f"limits.{kind}.{index}: the bound [{lower:g}, {upper:g}] is empty")
                continue
            size = 0.5 * (upper - lower) if len(finite) == 2 else (finite[0] or 1.0)
            row = None
            if kind in STATE_KINDS:
                row = np.zeros(N)
                if kind == "joint_angle":
                    row[index] = 1.0
                elif kind == "joint_velocity":
                    row[n + index] = 1.0
                else:
                    row[layout.state_blocks["phi"]] = flexible[index]
            items.append(LimitItem(kind, index, float(lower), float(upper), float(size), row))
    if errors:
        raise ConfigError(errors)
    if layout.timing:
        items.append(path_speed_limit(layout))
    return tuple(items)


def path_speed_limit(layout, speed: float = 1.0) -> LimitItem:
    """``s_dot >= 0`` on a tip path in s: the motion never runs backwards along the path. With
    ``s(0) = 0`` and ``s(tf) = 1`` it also keeps ``s`` in ``[0, 1]``. ``speed`` (1/s) is the
    limit's size, what makes its penalty dimensionless: ``1 / tf`` is the mean speed, so the
    default suits final times of the order of a second."""
    row = np.zeros(layout.N)
    row[layout.path_index + 1] = 1.0
    return LimitItem(PATH_SPEED, 0, 0.0, np.inf, float(speed), row)


def limited_problem(base: OptimalControlProblem, limits, progress=None) -> LimitedProblem:
    """``base`` with the bounded items of ``limits`` (the torque module derived or loaded when
    a torque is limited)."""
    items = resolve_limits(limits, base.arm, base.layout)
    module = None
    if any(item.kind == "torque" for item in items):
        module = limits_module(base.arm.structure, progress)
    return LimitedProblem(base, items, module)


class _Law(NamedTuple):
    """The limited control law at m points (points first)."""

    u: np.ndarray  # (m, nu)
    qdd: np.ndarray  # (m, nq)
    mu: np.ndarray  # (m, k), the task constraint's multipliers
    nu: np.ndarray  # (m, n), the torques' multipliers eps b'(tau), zero where unlimited
    values: np.ndarray  # (m, K), each control limit's value (torque, u)
    barrier: np.ndarray  # (m,), eps sum b over the control limits
    curvature: np.ndarray  # (m, K), b''(s) of each control limit (unweighted)
    E: np.ndarray  # (m, k, nq), the task's Jacobian in qdd
    M1: np.ndarray | None  # (m, T, nq), the limited torques' rows of M
    jets: tuple | None = None  # the path's X(s), ..., X^(4)(s) on a path in s


class LimitedProblem(OptimalControlProblem):
    """:class:`OptimalControlProblem` with limits smoothed at ``eps`` (module docstring).

    Parameters
    ----------
    base : OptimalControlProblem
        The unconstrained problem (its arm, module, task, weights and ends are shared).
    items : sequence of LimitItem
    torque_module : module or None
        The generated ``torque_gradient`` (``flexbvp.ocp.generated_code.limits_module``);
        needed with a torque limit.
    eps : float
        The smoothing weight, dimensionless.
    cost_scale : float
        What ``eps`` is relative to: the unconstrained optimum's cost per second.
    """

    def __init__(
        self,
        base: OptimalControlProblem,
        items: Sequence[LimitItem],
        torque_module: ModuleType | None = None,
        *,
        eps: float = 1e-2,
        cost_scale: float = 1.0,
    ) -> None:
        self.__dict__.update(base.__dict__)
        self.items = tuple(items)
        self.torque_module = torque_module
        self.eps = float(eps)
        self.cost_scale = float(cost_scale)
        if any(item.kind == "torque" for item in self.items) and torque_module is None:
            raise ValueError("a torque limit needs the generated torque_gradient module")

    # parameters ---------------------------------------------------------------------------
    def at(
        self,
        *,
        eps: float | None = None,
        items: Sequence[LimitItem] | None = None,
        cost_scale: float | None = None,
    ) -> LimitedProblem:
        """A copy at another ``eps``, cost scale or with other (e.g. widened) limits;
        everything else, the generated code and the remembered path accelerations included,
        is shared."""
        other = copy.copy(self)
        if eps is not None:
            other.eps = float(eps)
        if cost_scale is not None:
            other.cost_scale = float(cost_scale)
        if items is not None:
            other.items = tuple(items)
        return other

    @property
    def weight(self) -> float:
        """``eps * cost_scale``: what multiplies the dimensionless barriers and penalties."""
        return self.eps * self.cost_scale

    @property
    def knee(self) -> float:
        """Where the state limits' penalty is continued by its Taylor polynomial (in parts of
        the limit's size): ``eps``, far below the ``~ eps^(1/3)`` the extremal keeps, and stiff
        enough outside (curvature ``~ 1 / eps^2``) that no extremal settles there (with
        ``sqrt(eps)`` one did, 0.5 % beyond a tip-deflection limit of problem 1)."""
        return self.eps

    @property
    def path_speed_slack(self) -> float:
        """How far below 0 the penalty of ``s_dot >= 0`` puts its pole (in parts of the
        limit's size): ``eps^(2/3)``, at most :data:`PATH_SPEED_SLACK_MAX`.

        A rest end fixes ``s_dot = 0``, on the limit itself. With the pole there the costate
        ``lambda_s_dot`` jumps by ``O(cost_scale / s_ddot)`` within ``~ eps / s_ddot`` of that
        end, whatever ``eps``: a layer no mesh resolves at a tight tolerance when ``eps`` is
        small. At a margin ``eps^(2/3)`` the jump is ``O(eps^(1/3))`` and its layer
        ``eps^(1/3)`` times wider. The cap keeps every plan of the smoothing within half the
        tolerance a state limit may be left by; at a large ``eps`` (the slack below the knee)
        the ends run on the penalty's continuation, as with the pole at 0."""
        return min(self.eps ** (2.0 / 3.0), PATH_SPEED_SLACK_MAX)

    @property
    def control_items(self) -> tuple[LimitItem, ...]:
        return tuple(item for item in self.items if item.kind in CONTROL_KINDS)

    @property
    def state_items(self) -> tuple[LimitItem, ...]:
        return tuple(item for item in self.items if item.kind in (*STATE_KINDS, PATH_SPEED))

    # the control law ------------------------------------------------------------------------
    def _law(self, t: np.ndarray, y: np.ndarray, R_scale: float) -> _Law:
        lay = self.layout
        N, n = lay.N, lay.n
        x, lam = y[:N], y[N:]
        E, e_z, e_u, offset, jets = self._system_and_jets(t, x)
        self._check_regular(t, e_z, x)
        m = x.shape[1]
        zc, uc = lay.z_columns, lay.u_columns
        lam_vel = _points_first(lam[lay.velocity_index])
        e_z_t = np.swapaxes(e_z, 1, 2)
        mu0 = np.linalg.solve(e_z_t, lam_vel[:, zc][..., None])[..., 0]
        g = lam_vel[:, uc] - np.einsum("mku,mk->mu", e_u, mu0)
        nu_count = uc.size
        P, p0 = _affine_accelerations(lay, e_z, e_u, offset)  # qdd(u) = P u + p0 here
        R = R_scale * self.R
        items = self.control_items
        torques = [item for item in items if item.kind == "torque"]
        joints = [item.index for item in torques]
        M1 = None
        if torques:
            mass, forcing = self.arm.dynamics(*self.split(x))
            M1, A, tau0 = _torque_form(lay, mass, forcing, joints, P, p0)
        lower = np.array([item.lower for item in items])
        upper = np.array([item.upper for item in items])
        sizes = np.array([item.size for item in items])
        if torques:  # with an acceleration box on a component besides, or alone (nu = 1)
            T = len(torques)
            slope = np.zeros((m, len(items), nu_count))
            offset_k = np.zeros((m, len(items)))
            slope[:, :T] = A
            offset_k[:, :T] = tau0
            for i, item in enumerate(items[T:], start=T):
                slope[:, i, item.index] = 1.0  # an acceleration box on its component
            u, gap_lower, gap_upper = self._affine_law(R, g, slope, offset_k, lower, upper)
            # where a torque's gap is small, again with its affine form in long double
            # (_limited_torques); elsewhere the double form's round-off is harmless
            # (_EXTENDED_GAP)
            gaps = np.minimum(gap_lower[:, :T], gap_upper[:, :T]) / sizes[:T]
            tight = np.flatnonzero(~np.all(gaps >= _EXTENDED_GAP, axis=1))
            if tight.size:
                slope[tight, :T], offset_k[tight, :T] = self._limited_torques(
                    t, x, joints, jets, P, p0, tight
                )
                u[tight], gap_lower[tight], gap_upper[tight] = self._affine_law(
                    R, g[tight], slope[tight], offset_k[tight], lower, upper
                )
            values = np.einsum("mku,mu->mk", slope, u) + offset_k
        elif nu_count == 1:  # an acceleration box alone
            slope, offset_k = np.ones((m, len(items))), np.zeros((m, len(items)))
            u1, gap_lower, gap_upper = affine_barrier_control(
                2.0 * R[0, 0], g[:, 0], slope, offset_k, lower, upper, self.weight
            )
            u = u1[:, None]
            values = slope * u + offset_k
        else:  # acceleration boxes alone, each on its own redundant joint (diagonal R)
            box_lower, box_upper = np.full(nu_count, -np.inf), np.full(nu_count, np.inf)
            for item in items:
                box_lower[item.index], box_upper[item.index] = item.lower, item.upper
            unconstrained = -0.5 * np.linalg.solve(R, g.T).T
            u = unconstrained.copy()
            boxed = np.array([item.index for item in items])
            law, _ = box_control(
                ControlBox(box_lower[boxed], box_upper[boxed]),
                g[:, boxed].T,
                2.0 * np.diag(R)[boxed],
                self.weight,
            )
            u[:, boxed] = law.T
            values = u[:, boxed]
            gap_lower, gap_upper = values - lower, upper - values
        log_terms, slopes, curvature = log_barrier(gap_lower, gap_upper, sizes)
        barrier = self.weight * np.sum(log_terms, axis=1)
        qdd = np.einsum("mqu,mu->mq", P, u) + p0
        nu = np.zeros((m, n))
        adjoint = lam_vel.copy()
        if torques:
            nu[:, joints] = self.weight * slopes[:, : len(torques)]
            adjoint += np.einsum("mtq,mt->mq", M1, nu[:, joints])
        mu = np.linalg.solve(e_z_t, adjoint[:, zc][..., None])[..., 0]
        return _Law(u, qdd, mu, nu, values, barrier, curvature, E, M1, jets)

    def _affine_law(self, R, g, slope, offset, lower, upper):
        """The control law under the affine limits ``lower < slope u + offset < upper`` (the
        points first): ``u`` (m, nu) and the gaps (m, K), by the scalar law for one control."""
        if slope.shape[2] == 1:
            u1, gap_lower, gap_upper = affine_barrier_control(
                2.0 * R[0, 0], g[:, 0], slope[..., 0], offset, lower, upper, self.weight
            )
            return u1[:, None], gap_lower, gap_upper
        return affine_barrier_control_vector(2.0 * R, g, slope, offset, lower, upper, self.weight)

    def _limited_torques(self, t, x, joints, jets, P, p0, points):
        """The limited torques' affine form in the control at the states ``x[:, points]``,
        ``tau = A u + c`` (``A`` (p, T, nu), ``c`` (p, T)), with ``qdd(u) = P u + p0`` at every
        point of ``x`` (the double ``P``, ``p0`` of the law, a first guess), ``t`` the times
        and ``jets`` the path's (on a path in s) of all points.

        Where a torque limit binds, ``c`` is a small difference of torque terms much larger
        than the bound, and the barrier's gap ``bound - A u - c`` is smaller still (``~ eps``):
        the multiplier ``nu = w / gap`` carries ``c``'s round-off amplified by ``nu^2 / w``,
        which grows like ``1 / eps`` (docs/solver.md, "The elbow's torque", where it is
        measured). So ``A`` and ``c`` are formed in long double: the reduced system by
        :meth:`_extended_system`, its solves refined in long double (:func:`_refined_solve`),
        the torques by the law's own formation (:func:`_affine_accelerations`,
        :func:`_torque_form`). Rounded to double, ``c`` keeps only its own representation
        error, and every gap is formed from it without further cancellation (by the laws)."""
        lay = self.layout
        mass, forcing, E, offset = self._extended_system(t, x, jets, points)
        P, p0 = _affine_accelerations(
            lay, E[:, :, lay.z_columns], E[:, :, lay.u_columns], offset, (P[points], p0[points])
        )
        _, A, c = _torque_form(lay, mass, forcing, joints, P, p0)
        return A.astype(float), c.astype(float)

    def _extended_system(self, t, x, jets, points):
        """The arm's ``M`` (arm_nq, arm_nq, p) and ``d`` (arm_nq, p), points last, and the
        reduced system's ``E`` (p, K, nq) and ``offset`` (p, K), points first, at the states
        ``x[:, points]``, all in long double: the arm's rows of ``E qdd + e`` taken from the
        generated ``extended_dynamics`` and ``extended_kinematics_<tip>`` as the generated
        ``constraint`` takes them from the arm (``flexbvp.ocp.conditions``: the task's rows of
        the tip's Jacobian and ``Jdot qd``, then the elastic rows of ``M`` and ``d``), the
        task's terms joined by :func:`flexbvp.ocp.problem.reduced_system`, as in double. ``t``
        and ``jets`` (a path in s) are those of every point of ``x``."""
        lay = self.layout
        every = x.shape[1]
        x = x[:, points]
        q, qd = self.split(x)
        module, params = self.torque_module, self.arm.params
        mass, forcing = _generated(module.extended_dynamics, q, qd, params)
        kinematics = getattr(module, f"extended_kinematics_{self.module.TIP_POINT}")
        jacobian, jdot_qd = _generated(kinematics, q, qd, params)
        rows = [_TIP_ROWS[c] for c in self.module.TASK_COORDINATES]
        E_arm = np.concatenate([jacobian[rows], mass[lay.n :]])
        e_arm = np.concatenate([jdot_qd[rows], forcing[lay.n :]])
        if lay.timing:
            path = (jets[1][:, points], jets[2][:, points], x[lay.path_index + 1])
            E, offset = reduced_system(lay, E_arm, e_arm, path=path)
        else:  # X''(t) of every point (remembered per mesh), then the points'
            xdd = np.broadcast_to(self._tip_acceleration(t), (lay.task_rows, every))
            E, offset = reduced_system(lay, E_arm, e_arm, tip_acceleration=xdd[:, points])
        return mass, forcing, _points_first(E), _points_first(offset)

    def control(self, t: np.ndarray, y: np.ndarray, R_scale: float = 1.0) -> np.ndarray:
        if not self.control_items:
            return super().control(t, y, R_scale)
        return self._law(t, y, R_scale).u.T

    # the state limits' penalty --------------------------------------------------------------
    def _penalty(self, x: np.ndarray):
        """``(P, dP/dx, d2P/dx2)`` of the state limits at the points: (m,), (N, m), (N, N, m)."""
        items = self.state_items
        N, m = self.layout.N, x.shape[1]
        value, grad, hess = np.zeros(m), np.zeros((N, m)), np.zeros((N, N, m))
        for item in items:
            s = item.row @ x
            # s_dot >= 0 penalised from just below 0 (path_speed_slack)
            slack = self.path_speed_slack * item.size if item.kind == PATH_SPEED else 0.0
            for side, bound in ((-1.0, item.lower - slack), (1.0, item.upper)):
                if not np.isfinite(bound):
                    continue  # an open side
                gap = side * (bound - s)
                P, dP, d2P = extended_inverse_penalty(gap / item.size, self.weight, self.knee)
                # the margin gap / size falls with s on the upper side, rises on the lower
                value += P
                grad += np.outer(item.row, -side * dP / item.size)
                hess += np.einsum("i,j,m->ijm", item.row, item.row, d2P / item.size**2)
        return value, grad, hess

    # the boundary-value problem -------------------------------------------------------------
    def rhs(self, t: np.ndarray, y: np.ndarray, R_scale: float = 1.0) -> np.ndarray:
        lay = self.layout
        N = lay.N
        if not self.control_items:
            out = super().rhs(t, y, R_scale)
        else:
            law = self._law(t, y, R_scale)
            x, lam = y[:N], y[N:]
            G = self._gradient(x, law.qdd.T, law.mu.T, law.jets)
            if np.any(law.nu):
                G = G - self._torque_gradient(x, law.qdd.T, law.nu.T)
            out = np.empty_like(y)
            out[lay.position_index] = x[lay.velocity_index]
            out[lay.velocity_index] = law.qdd.T
            lam_dot = -2.0 * self.Q @ x + G
            lam_dot[lay.velocity_index] -= lam[lay.position_index]
            out[N:] = lam_dot
        if self.state_items:
            _, grad, _ = self._penalty(y[:N])
            out[N:] -= grad
        return out

    def rhs_jacobian(self, t: np.ndarray, y: np.ndarray, R_scale: float = 1.0) -> np.ndarray:
        N = self.layout.N
        if self.control_items:
            jac = self._control_limits_jacobian(t, y, R_scale)
        else:
            jac = super().rhs_jacobian(t, y, R_scale)
        if self.state_items:
            _, _, hess = self._penalty(y[:N])
            jac[N:, :N] -= hess
        return jac

    def _control_limits_jacobian(self, t, y, R_scale: float) -> np.ndarray:
        """``d y' / d y`` with control limits, by implicit differentiation of the pointwise
        conditions in ``w = (qdd, mu, nu)`` (module docstring):

            E qdd + e = 0,
            lambda_vel + M_1^T nu - E^T mu + [2 R u + eps beta'(u)]_u = 0,
            nu - eps b'(tau(x, qdd)) = 0,

        so ``dw = -F_w^{-1} F_(x, lambda)`` per point, and the costate equation's terms
        ``G(x, qdd, mu) - T(x, qdd, nu)`` chain through it (the generated ``hessian`` and
        ``torque_hessian``)."""
        lay = self.layout
        N, nq, k = lay.N, lay.nq, lay.constraints
        law = self._law(t, y, R_scale)
        m = y.shape[1]
        x = y[:N]
        h_mx, h_qx, h_xx = self._hessian(x, law.qdd.T, law.mu.T, law.jets)
        items = self.control_items
        torques = [i for i, item in enumerate(items) if item.kind == "torque"]
        joints = [items[i].index for i in torques]
        T = len(torques)
        if T:
            t_mx, t_qx, t_xx = self._torque_hessian(x, law.qdd.T, law.nu.T)
            t_mx = t_mx[:, joints]
        else:
            t_mx, t_qx, t_xx = np.zeros((m, 0, N)), np.zeros((m, nq, N)), np.zeros((m, N, N))
        curvature = self.weight * law.curvature
        uc = lay.u_columns
        # the control's own block: 2 R + eps beta''(u) (the acceleration boxes)
        control_block = np.broadcast_to(2.0 * R_scale * self.R, (m, uc.size, uc.size)).copy()
        for i, item in enumerate(items):
            if item.kind == "acceleration":
                control_block[:, item.index, item.index] += curvature[:, i]
        size = nq + k + T
        F_w = np.zeros((m, size, size))
        F_w[:, :k, :nq] = law.E
        F_w[:, k + uc[:, None], uc[None, :]] = control_block
        F_w[:, k : k + nq, nq : nq + k] = -np.swapaxes(law.E, 1, 2)
        F_w[:, k + nq :, nq + k :] = np.eye(T)
        if T:
            F_w[:, k : k + nq, nq + k :] = np.swapaxes(law.M1, 1, 2)
            F_w[:, k + nq :, :nq] = -curvature[:, torques, None] * law.M1
        F_y = np.zeros((m, size, 2 * N))
        F_y[:, :k, :N] = h_mx
        F_y[:, k : k + nq, :N] = t_qx - h_qx
        F_y[:, k + np.arange(nq), N + lay.velocity_index] = 1.0
        if T:
            F_y[:, k + nq :, :N] = -curvature[:, torques, None] * t_mx
        dw = -np.linalg.solve(F_w, F_y)
        dqdd, dmu, dnu = dw[:, :nq], dw[:, nq : nq + k], dw[:, nq + k :]

        jac = np.zeros((m, 2 * N, 2 * N))
        jac[:, lay.position_index, lay.velocity_index] = 1.0
        jac[:, lay.velocity_index, :] = dqdd
        jac[:, N:, :N] = -2.0 * self.Q + h_xx - t_xx
        jac[:, N:, :] += (
            np.swapaxes(h_qx - t_qx, 1, 2) @ dqdd
            + np.swapaxes(h_mx, 1, 2) @ dmu
            - np.swapaxes(t_mx, 1, 2) @ dnu
        )
        jac[:, N + lay.velocity_index, N + lay.position_index] -= 1.0
        return np.moveaxis(jac, 0, -1)

    def _torque_gradient(self, x, qdd, nu) -> np.ndarray:
        """The generated ``T = d/dx [nu^T tau]`` (points last), zero in ``s, s_dot`` on a path
        in s (the torques are the arm's)."""
        lay = self.layout
        if not lay.timing:
            return _generated(self.torque_module.torque_gradient, x, qdd, nu, self.arm.params)
        T = np.zeros((lay.N, x.shape[1]))
        T[: lay.arm_N] = _generated(
            self.torque_module.torque_gradient,
            x[: lay.arm_N],
            qdd[: lay.arm_nq],
            nu,
            self.arm.params,
        )
        return T

    def _torque_hessian(self, x, qdd, nu) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The generated ``(Tmx, Tqx, Txx)``, points first, padded with the path's zero rows and
        columns on a path in s."""
        lay = self.layout
        if not lay.timing:
            return tuple(
                _points_first(a)
                for a in _generated(self.torque_module.torque_hessian, x, qdd, nu, self.arm.params)
            )
        N_arm, nq_arm, m = lay.arm_N, lay.arm_nq, x.shape[1]
        t_mx_arm, t_qx_arm, t_xx_arm = _generated(
            self.torque_module.torque_hessian, x[:N_arm], qdd[:nq_arm], nu, self.arm.params
        )
        t_mx = np.zeros((lay.n, lay.N, m))
        t_mx[:, :N_arm] = t_mx_arm
        t_qx = np.zeros((lay.nq, lay.N, m))
        t_qx[:nq_arm, :N_arm] = t_qx_arm
        t_xx = np.zeros((lay.N, lay.N, m))
        t_xx[:N_arm, :N_arm] = t_xx_arm
        return _points_first(t_mx), _points_first(t_qx), _points_first(t_xx)

    def finite_difference_jacobian(
        self, t: np.ndarray, y: np.ndarray, R_scale: float = 1.0
    ) -> np.ndarray:
        """``d y' / d y`` by forward differences, every column at once: one right-hand side
        on ``2N + 1`` copies of the points. The step is relative to each component's own size
        on this mesh (the costates of the deflection problem are small: NOTES in
        docs/solver.md, "Scaling")."""
        n2, m = y.shape
        t = np.broadcast_to(np.atleast_1d(np.asarray(t, dtype=float)), (m,))
        base = self.rhs(t, y, R_scale)
        typical = np.max(np.abs(y), axis=1, keepdims=True)
        step = np.sqrt(np.finfo(float).eps) * np.maximum(
            np.abs(y), np.maximum(1e-3 * typical, 1e-12)
        )
        shifted = np.repeat(y[:, None, :], n2, axis=1)  # [:, k, :]: component k moved
        columns = np.arange(n2)
        shifted[columns, columns, :] += step
        step = shifted[columns, columns, :] - y  # the step actually taken
        moved = self.rhs(np.tile(t, n2), shifted.reshape(n2, n2 * m), R_scale)
        return (moved.reshape(n2, n2, m) - base[:, None, :]) / step[None, :, :]

    # what is reported -----------------------------------------------------------------------
    def barrier_cost(self, t: np.ndarray, y: np.ndarray, R_scale: float = 1.0) -> np.ndarray:
        """The smoothing's part of the running cost, shape (m,): ``eps cost_scale`` times the
        barriers and penalties (not in :meth:`running_cost`, the problem's own cost)."""
        N = self.layout.N
        total = np.zeros(y.shape[1])
        if self.control_items:
            total += self._law(t, y, R_scale).barrier
        if self.state_items:
            total += self._penalty(y[:N])[0]
        return total

    def limit_values(self, t: np.ndarray, y: np.ndarray, R_scale: float = 1.0) -> dict:
        """``{item: values (m,)}``: each limited quantity along ``y`` (a torque, an
        acceleration, ``c^T x``)."""
        out = {}
        if self.control_items:
            law = self._law(t, y, R_scale)
            out.update(zip(self.control_items, law.values.T, strict=True))
        for item in self.state_items:
            out[item] = item.row @ y[: self.layout.N]
        return out

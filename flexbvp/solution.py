"""The result of a planning run: an interpolant over ``[0, tf]`` and everything derived from it.

Non-convergence is a result, not an exception (as SciPy's ``BVPResult``): a ``Solution`` always
carries ``success``, ``status``, ``message`` and the solver's counters, and its trajectory is the
best iterate the solver had.

A ``Solution`` is a snapshot (as SciPy's ``OptimizeResult``): it owns what it was made with (the
problem, the reduced dynamics it evaluates, the mesh and interpolant) and its diagnostics (the
warnings, the second-order verdict, the stiffening estimate, the residual vibration), computed
once by the solve (:func:`flexbvp.diagnostics.diagnose`) and only read afterwards. Reading a
property never solves or simulates anything; reusing the planning that built it for another
solve changes nothing it reports.

Integrals are taken on the solution's own mesh (:mod:`flexbvp.ocp.costs`), maxima on ``SAMPLES``
uniform points (docs/outputs.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ._version import __version__
from .diagnostics import Diagnostics, diagnose
from .ocp.costs import Integrals, solution_integrals
from .solvers.conjugate_points import JacobiCheck

SAMPLES = 4001
#: ``status`` of a result whose solver converged but whose tip is off the path by more than the
#: bound (:class:`flexbvp.diagnostics.Tracking`); the methods' own codes are 0 to 6.
STATUS_OFF_PATH = 10


@dataclass
class SolverStats:
    method: str
    time_s: float
    nodes: int
    iterations: int
    max_residual: float
    continuation_steps: int
    steps: list = field(default_factory=list)  # one dict per continuation step
    fallback: str = ""  # what happened when the first method failed (method: auto)

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "time_s": self.time_s,
            "nodes": self.nodes,
            "iterations": self.iterations,
            "max_residual": self.max_residual,
            "continuation_steps": self.continuation_steps,
            "steps": self.steps,
            "fallback": self.fallback,
        }


class Solution:
    """An optimal (or best-effort) trajectory of a planning problem, diagnosed once.

    Parameters
    ----------
    planning : flexbvp.planner.Planning
        The built problem the trajectory solves. Not kept: the solution takes the problem, the
        reduced dynamics it evaluates (``ocp``), the arm model and the projection of the start.
    bvp_solution : flexbvp.solvers.BVPSolution
        What the boundary-value method returned.
    stats : SolverStats
    R_scale : float
        The control weight the trajectory was solved at, as a multiple of the problem's R: 1
        when converged, else the last converged continuation step's.
    extremals : list of dict, optional
        Every distinct extremal the search found, this one marked ``chosen``.
    second_order : JacobiCheck, optional
        Jacobi's check already made on this trajectory (not made again).
    notes : sequence of str
        What the search has to say about the result (listed first among the warnings).
    control_nodes : ndarray, shape (nu, m), optional
        The controls at the mesh nodes when they are the plan's own (a direct method's plan,
        :mod:`flexbvp.direct_plan`, whose ``ocp`` gives them), not the control law's along the
        costates; an output folder saves them to rebuild the plan.

    The constructor diagnoses the result (:func:`flexbvp.diagnostics.diagnose`). A result whose
    tip is off the path by more than the tracking bound is not a success, whatever the solver
    said: ``status`` :data:`STATUS_OFF_PATH`, the error in ``message`` and in the warnings.

    Attributes
    ----------
    success : bool
    status : int
    message : str
    t_final : float
    mesh : ndarray, shape (m,)
        The solver's mesh.
    y_mesh : ndarray, shape (2N, m)
        ``[x; lambda]`` on the mesh.
    problem : flexbvp.config.Problem
    ocp : flexbvp.ocp.problem.OptimalControlProblem
        The reduced dynamics and necessary conditions it was solved with.
    arm : flexbvp.model.arm.Arm
    layout : the state layout of ``ocp``.
    projection : flexbvp.ocp.task.Projection
        What the consistency projection changed in the initial joint angles.
    diagnostics : flexbvp.diagnostics.Diagnostics
    extra_warnings : list of str
        Warnings a later stage of the search adds to a finished result (listed last).
    control_nodes : ndarray, shape (nu, m), or None
        A direct plan's own controls at the mesh nodes (the parameter above); None for an
        extremal, whose controls come from the costates.
    """

    def __init__(
        self,
        planning,
        bvp_solution,
        stats: SolverStats,
        *,
        R_scale: float = 1.0,
        extremals: list[dict] | None = None,
        second_order: JacobiCheck | None = None,
        notes=(),
        control_nodes: np.ndarray | None = None,
    ):
        self.problem = planning.problem
        self.ocp = planning.ocp
        self.arm = planning.ocp.arm
        self.layout = planning.ocp.layout
        self.projection = planning.projection
        self.extremals: list[dict] = [dict(e) for e in extremals or []]
        self.R_scale = float(R_scale)
        self.success = bool(bvp_solution.success)
        self.status = int(bvp_solution.status)
        self.message = str(bvp_solution.message)
        self.stats = stats
        self.mesh = np.asarray(bvp_solution.t)
        self.y_mesh = np.asarray(bvp_solution.y)
        self._sol = bvp_solution.sol
        self.control_nodes = None if control_nodes is None else np.asarray(control_nodes)
        self.t_final = float(planning.ocp.t_final)
        self.extra_warnings: list[str] = []
        # a problem with limits: what the smoothing of its barriers did (flexbvp.search.limited)
        self.smoothing: dict | None = None
        # t_final free: where the search left it (flexbvp.search.timing_law)
        self.free_time: dict | None = None
        self.diagnostics: Diagnostics = diagnose(self, notes=notes, second_order=second_order)
        if self.success and self.diagnostics.tracking.off_path:
            self.success = False
            self.status = STATUS_OFF_PATH
            self.message = self.diagnostics.tracking.describe()

    # the trajectory ------------------------------------------------------------------------
    def y(self, t) -> np.ndarray:
        """``[x; lambda]`` at times ``t`` -> shape (2N, len(t))."""
        t = self._checked_times(t)
        return np.asarray(self._sol(t))

    def _checked_times(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        slack = 1e-12 * max(1.0, self.t_final)
        if t.size and not (np.min(t) >= -slack and np.max(t) <= self.t_final + slack):
            raise ValueError(
                f"times must lie in [0, {self.t_final:g}] s, the interval solved on "
                f"(got {np.min(t):g} to {np.max(t):g}); the trajectory is not extrapolated"
            )
        return np.clip(t, 0.0, self.t_final)

    def evaluate(self, t) -> dict:
        """Every trajectory quantity at times ``t`` (shape (m,)).

        Returns
        -------
        dict of ndarray
            ``t``; ``theta, theta_dot`` (n, m); ``phi, phi_dot`` (r, m); on a tip path in s
            ``s, s_dot`` (1, m) too; ``lambda`` (N, m);
            ``u`` (n - s, m; and ``s_ddot`` last on a path in s); ``qdd`` (n + r, m; and
            ``s_ddot`` last); ``tau`` (n, m) from eq. (1); ``tip_rigid`` and
            ``tip_elastic`` (2, m); ``tip_deflection`` (m,) = ``|elastic - rigid|``;
            ``tracking_error`` (m,) over the constrained coordinates, with the tip point the task
            uses; ``link_rates`` (n, m) absolute angular rates of the links' rigid frames.
        """
        ocp, lay = self.ocp, self.layout
        t = self._checked_times(t)
        y = self.y(t)
        x = y[: lay.N]
        parts = lay.state_parts(x)
        u = ocp.control(t, y, self.R_scale)
        qdd = ocp.accelerations(t, x, u)
        q, qd = ocp.split(x)
        tau = self.arm.torques(q, qd, qdd[: lay.arm_nq])  # the arm's (s_ddot is the path's)
        kin = self.arm.kinematics(q, qd)
        task = self.problem.task
        rows = [{"x": 0, "y": 1}[c] for c in task.coordinates]
        X = self.prescribed_tip({"t": t, **parts})
        tracking = np.linalg.norm(kin[f"tip_{task.tip_point}"][rows] - X, axis=0)
        return {
            "t": t,
            **parts,
            "lambda": y[lay.N :],
            "u": u,
            "qdd": qdd,
            "tau": tau,
            "tip_rigid": kin["tip_rigid"],
            "tip_elastic": kin["tip_elastic"],
            "tip_deflection": np.linalg.norm(kin["tip_elastic"] - kin["tip_rigid"], axis=0),
            "tracking_error": tracking,
            "link_rates": np.cumsum(parts["theta_dot"], axis=0),
        }

    def prescribed_tip(self, points: dict) -> np.ndarray:
        """The path's constrained coordinates, shape (dim, m), at ``points`` (a dict of
        :meth:`evaluate`): ``X(t)``, or, on a tip path in s, ``X(s(t))`` at the point the
        timing law has reached."""
        task = self.problem.task
        if task.path_parameter == "s":
            return task.path_jets(np.asarray(points["s"])[0], order=0)[0]
        return task.tip_jets(points["t"])[0]

    @cached_property
    def samples(self) -> dict:
        """:meth:`evaluate` on ``SAMPLES`` uniform points of ``[0, tf]`` (remembered)."""
        return self.evaluate(np.linspace(0.0, self.t_final, SAMPLES))

    # convenience views ----------------------------------------------------------------------
    @property
    def theta(self):
        return self.samples["theta"]

    @property
    def t(self):
        return self.samples["t"]

    # costs and metrics ----------------------------------------------------------------------
    @cached_property
    def _integrals(self) -> Integrals:
        return solution_integrals(self.ocp, _MeshSolution(self.mesh, self._sol), self.R_scale)

    @property
    def cost(self) -> dict:
        """``total = w tf + int F dt``, ``state = int x^T Q x dt``, ``control = int u^T R u dt``
        (the timing law's ``R_s s_ddot^2`` included), on the solution's own mesh
        (:func:`flexbvp.ocp.costs.solution_integrals`); ``time = w tf`` only when the objective
        weighs the final time (``objective.time``, 1 for ``kind: time``): the cost the search
        minimised, so that a minimum-time plan's cost is not reported without its main term."""
        integrals = self._integrals
        cost = {"total": integrals.total, "state": integrals.state, "control": integrals.control}
        weight = float(getattr(self.problem.objective, "time_weight", 0.0) or 0.0)
        if weight > 0.0:
            cost["time"] = weight * self.t_final
            cost["total"] = integrals.total + cost["time"]
        return cost

    @property
    def metrics(self) -> dict:
        """The paper's J1 and J2 (on the mesh, as the cost) and the maxima listed in
        docs/outputs.md (on ``SAMPLES`` uniform points)."""
        s = self.samples
        residual = self.residual
        return {
            "J_deflection": self._integrals.J_deflection,
            "J_joint_velocity": self._integrals.J_joint_velocity,
            "max_tip_deflection": float(np.max(s["tip_deflection"])),
            "max_tracking_error": float(np.max(s["tracking_error"])),
            "max_abs_torque": [float(v) for v in np.max(np.abs(s["tau"]), axis=1)],
            # which tip the tracking error is of (task.tip_point)
            "tracked_tip": self.problem.task.tip_point,
            "residual_vibration": residual.largest if residual is not None else None,
            "residual_energy": residual.energy if residual is not None else None,
        }

    # the diagnostics, as the solve computed them ---------------------------------------------
    @property
    def warnings(self) -> list[str]:
        """What a user must see about this result (also printed on stderr by the CLI)."""
        return [*self.diagnostics.warnings, *self.extra_warnings]

    @property
    def notes(self) -> list[str]:
        """What is worth knowing about this result but asks for nothing (report and summary)."""
        return list(self.diagnostics.notes)

    @property
    def second_order(self) -> JacobiCheck:
        """Jacobi's condition along the trajectory (:mod:`flexbvp.solvers.conjugate_points`)."""
        return self.diagnostics.second_order

    @property
    def stiffening_estimate(self) -> dict | None:
        """How far to trust a plan made without geometric stiffening (docs/outputs.md)."""
        estimate = self.diagnostics.stiffening_estimate
        return None if estimate is None else dict(estimate)

    @property
    def residual(self):
        """The free vibration after ``tf`` with the joints braked
        (:mod:`flexbvp.model.free_vibration`)."""
        return self.diagnostics.residual

    def summary(self) -> dict:
        """The solution's part of ``summary.json`` (the writers add the table's units:
        :func:`flexbvp.result_files.summary`)."""
        projection = self.projection.to_dict() if self.projection is not None else None
        return {
            "name": self.problem.name,
            "success": self.success,
            "message": self.message,
            "method": self.stats.method,
            "flexbvp_version": __version__,
            "objective": self.problem.objective.kind,
            "t_final": self.t_final,
            **self._timing_summary(),
            "cost": self.cost,
            "metrics": self.metrics,
            "solver": self.stats.to_dict(),
            "initial_projection": projection,
            "second_order": self.second_order.to_dict(),
            "warnings": self.warnings,
            "notes": self.notes,
            "stiffening_estimate": self.stiffening_estimate,
            "tracking": self.diagnostics.tracking.to_dict(),
            "R_scale": self.R_scale,
            "extremals": self.extremals,
        }

    def _timing_summary(self) -> dict:
        """``t_final_free`` on a tip path in s (the timing law is planned: tf may be free) and,
        when free, ``t_final_range`` and ``t_final_search`` (docs/outputs.md); nothing on a
        path in t, whose timing the path fixes."""
        task = self.problem.task
        if task.path_parameter != "s":
            return {}
        free = bool(task.t_final_free)
        if not free:
            return {"t_final_free": False}
        return {
            "t_final_free": True,
            "t_final_range": [float(v) for v in task.t_final_range],
            "t_final_search": self.free_time,
        }

    def _overview(self) -> tuple[str, list[tuple[str, str]]]:
        """The title and ``(label, text)`` rows that :meth:`__repr__` and :meth:`_repr_html_`
        show: success, method, costs, the key metrics, the solver's counters."""
        state = "converged" if self.success else f"NOT converged (status {self.status})"
        check = self.second_order
        if self.success and check.checked:
            state += ", a local minimum" if check.minimum else ", NOT a minimum"
        title = f"Solution {self.problem.name!r}: {state}, method {self.stats.method}"
        try:
            cost, metrics = self.cost, self.metrics
        except (ValueError, ArithmeticError, RuntimeError) as error:  # an unusable iterate
            return title, [("trajectory", f"cannot be evaluated ({error})")]
        residual = metrics["residual_vibration"]
        torques = ", ".join(f"{v:.3g}" for v in metrics["max_abs_torque"])
        rows = [
            ("cost", f"{cost['total']:.6g} = "
                     + (f"time {cost['time']:.6g} + " if "time" in cost else "")
                     + f"state {cost['state']:.6g} + control {cost['control']:.6g}"),
            ("J_deflection", f"{metrics['J_deflection']:.6g} m^2 s"),
            ("J_joint_velocity", f"{metrics['J_joint_velocity']:.6g} rad^2/s"),
            ("max tip deflection", f"{metrics['max_tip_deflection']:.3g} m"),
            ("max tracking error", f"{metrics['max_tracking_error']:.3g} m"),
            ("max |torque|", f"{torques} N m"),
            ("residual vibration", "none" if residual is None else f"{residual:.3g} m"),
            ("solver", f"{self.stats.nodes} nodes, max residual {self.stats.max_residual:.3g}, "
                       f"{self.stats.time_s:.3g} s"),
        ]  # fmt: skip
        if self.free_time is not None:
            rows.insert(0, ("t_final", self._free_time_text()))
        if not self.success:
            rows.insert(0, ("message", self.message))
        return title, rows

    def _free_time_text(self) -> str:
        """tf and where it sits in its range: free inside it, or held at a bound."""
        low, high = self.problem.task.t_final_range
        bound = (self.free_time or {}).get("bound")
        where = "inside the range" if bound is None else f"at the {bound} bound"
        return f"{self.t_final:.6g} s, free in [{low:g}, {high:g}] s, {where}"

    def __repr__(self) -> str:
        """A few lines: success and method, the costs, the key metrics, the warnings (each cut
        to one line; :attr:`warnings` has them whole)."""
        title, rows = self._overview()
        width = max(len(label) for label, _ in rows)
        lines = [f"<{title}"] + [f"  {label:<{width}}  {text}" for label, text in rows]
        warnings = self.warnings
        if warnings:
            lines.append(f"  {len(warnings)} warning{'s' if len(warnings) > 1 else ''}:")
            lines += [f"  - {w if len(w) <= 92 else w[:89] + '...'}" for w in warnings]
        return "\n".join(lines) + ">"

    def _repr_html_(self) -> str:
        """The same as :meth:`__repr__` as a small HTML table, the warnings whole (notebooks)."""
        from html import escape

        title, rows = self._overview()
        cells = "".join(
            f"<tr><th style='text-align:left'>{escape(label)}</th><td style='text-align:left'>"
            f"{escape(text)}</td></tr>"
            for label, text in rows
        )
        warnings = "".join(f"<li>{escape(w)}</li>" for w in self.warnings)
        listed = f"<p>{len(self.warnings)} warning(s):</p><ul>{warnings}</ul>" if warnings else ""
        return f"<div><strong>{escape(title)}</strong><table>{cells}</table>{listed}</div>"


@dataclass(frozen=True)
class _MeshSolution:
    """The mesh and the interpolant, as :func:`flexbvp.ocp.costs.solution_integrals` reads a
    solver's result."""

    t: np.ndarray
    sol: object

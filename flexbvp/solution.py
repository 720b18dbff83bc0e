"""The result of a planning run: an interpolant over ``[0, tf]`` and everything derived from it.

Non-convergence is a result, not an exception (as SciPy's ``BVPResult``): a ``Solution`` always
carries ``success``, ``status``, ``message`` and the solver's counters, and its trajectory is the
best iterate the solver had.

Integrals are taken on the solution's own mesh (:mod:`flexbvp.ocp.costs`), maxima on ``SAMPLES``
uniform points (docs/outputs.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ._version import __version__
from .exceptions import FlexbvpError
from .model.free_vibration import FreeVibration, free_vibration
from .ocp.costs import Integrals, solution_integrals
from .solvers.conjugate_points import JacobiCheck, jacobi_check

SAMPLES = 4001
#: The un-indexed columns of ``trajectory.csv`` (tip positions and errors), in file order.
TIP_COLUMNS = (
    "tip_x",
    "tip_y",
    "tip_x_rigid",
    "tip_y_rigid",
    "tip_deflection",
    "tracking_error",
)
#: The unit of each ``trajectory.csv`` column by its name without the index (docs/outputs.md).
#: Modes are normalised to a unit tip value, so elastic coordinates are in metres; "[J]" is the
#: unit of the cost (of ``x^T Q x`` integrated over time).
COLUMN_UNITS = {
    "t": "s",
    "theta": "rad",
    "theta_dot": "rad/s",
    "phi": "m",
    "phi_dot": "m/s",
    "u": "rad/s^2",
    "tau": "N m",
    **{name: "m" for name in TIP_COLUMNS},
    "lambda_theta": "[J]/rad",
    "lambda_theta_dot": "[J] s/rad",
    "lambda_phi": "[J]/m",
    "lambda_phi_dot": "[J] s/m",
}


def column_units(header: list[str], layout) -> dict[str, str]:
    """``{column: unit}`` for a ``trajectory.csv`` header of an arm with ``layout``."""
    costate_units = []
    for name, block in layout.state_blocks.items():
        costate_units += [COLUMN_UNITS[f"lambda_{name}"]] * (block.stop - block.start)
    units = {}
    for column in header:
        stem, _, index = column.rpartition("_")
        if column in COLUMN_UNITS:
            units[column] = COLUMN_UNITS[column]
        elif stem == "lambda":
            units[column] = costate_units[int(index) - 1]
        else:
            units[column] = COLUMN_UNITS[stem]
    return units


# Warning thresholds (docs/outputs.md, "warnings")
_DEFLECTION_FRACTION = 0.05  # tip deflection above 5 % of the link length
_RATE_FRACTION = 0.5  # link angular rate above half the first natural frequency
_CONTROL_SHARE = 0.10  # the R term above 10 % of the cost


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
    """An optimal (or best-effort) trajectory of a planning problem.

    Parameters
    ----------
    planning : flexbvp.planner.Planning
        The built problem (arm, reduced dynamics, weights, initial projection).
    bvp_solution : flexbvp.solvers.BVPSolution
        What the boundary-value method returned.
    stats : SolverStats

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
    ):
        self.planning = planning
        if second_order is not None:  # already made on this trajectory: not made again
            self.__dict__["second_order"] = second_order
        # every distinct extremal the search found (flexbvp.search.strategy), this one marked
        self.extremals: list[dict] = list(extremals or [])
        # the control weight this trajectory was solved at, as a multiple of the problem's R:
        # 1 when converged, else the last converged continuation step's. The solution's own,
        # so that reusing ``planning`` for another solve cannot change what this one means.
        self.R_scale = float(R_scale)
        self.problem = planning.problem
        self.success = bool(bvp_solution.success)
        self.status = int(bvp_solution.status)
        self.message = str(bvp_solution.message)
        self.stats = stats
        self.mesh = np.asarray(bvp_solution.t)
        self.y_mesh = np.asarray(bvp_solution.y)
        self._sol = bvp_solution.sol
        self._bvp_solution = bvp_solution  # its mesh and interpolant, for the integrals
        self.t_final = planning.ocp.t_final
        self.extra_warnings: list[str] = []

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
            ``t``; ``theta, theta_dot`` (n, m); ``phi, phi_dot`` (r, m); ``lambda`` (2(n+r), m);
            ``u`` (n - s, m); ``qdd`` (n + r, m); ``tau`` (n, m) from eq. (1); ``tip_rigid`` and
            ``tip_elastic`` (2, m); ``tip_deflection`` (m,) = ``|elastic - rigid|``;
            ``tracking_error`` (m,) over the constrained coordinates, with the tip point the task
            uses; ``link_rates`` (n, m) absolute angular rates of the links' rigid frames.
        """
        ocp = self.planning.ocp
        lay = ocp.layout
        t = self._checked_times(t)
        y = self.y(t)
        x = y[: lay.N]
        parts = lay.state_parts(x)
        u = ocp.control(t, y, self.R_scale)
        qdd = ocp.accelerations(t, x, u)
        q, qd = ocp.split(x)
        tau = self.planning.arm.torques(q, qd, qdd)
        kin = self.planning.arm.kinematics(q, qd)
        tip_point = self.problem.task.tip_point
        rows = [{"x": 0, "y": 1}[c] for c in self.problem.task.coordinates]
        X, _, _ = self.problem.task.tip_jets(t)
        tracking = np.linalg.norm(kin[f"tip_{tip_point}"][rows] - X, axis=0)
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

    @cached_property
    def samples(self) -> dict:
        """:meth:`evaluate` on ``SAMPLES`` uniform points of ``[0, tf]``."""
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
        return solution_integrals(self.planning.ocp, self._bvp_solution, self.R_scale)

    @cached_property
    def cost(self) -> dict:
        """``total = int F dt``, ``state = int x^T Q x dt``, ``control = int u^T R u dt``, on
        the solution's own mesh (:func:`flexbvp.ocp.costs.solution_integrals`)."""
        integrals = self._integrals
        return {"total": integrals.total, "state": integrals.state, "control": integrals.control}

    @cached_property
    def metrics(self) -> dict:
        """The paper's J1 and J2 (on the mesh, as the cost) and the maxima listed in
        docs/outputs.md (on ``SAMPLES`` uniform points)."""
        s = self.samples
        return {
            "J_deflection": self._integrals.J_deflection,
            "J_joint_velocity": self._integrals.J_joint_velocity,
            "max_tip_deflection": float(np.max(s["tip_deflection"])),
            "max_tracking_error": float(np.max(s["tracking_error"])),
            "max_abs_torque": [float(v) for v in np.max(np.abs(s["tau"]), axis=1)],
            # which tip the tracking error is of (task.tip_point)
            "tracked_tip": self.problem.task.tip_point,
            "residual_vibration": self.residual.largest,
            "residual_energy": self.residual.energy,
        }

    @cached_property
    def residual(self) -> FreeVibration:
        """The free vibration after ``tf`` with the joints held at their final angles, over
        ``output.residual_periods`` periods of the slowest mode
        (:mod:`flexbvp.model.free_vibration`)."""
        s = self.evaluate(np.array([self.t_final]))
        q = np.concatenate([s["theta"][:, -1], s["phi"][:, -1]])
        qd = np.concatenate([s["theta_dot"][:, -1], s["phi_dot"][:, -1]])
        periods = float(getattr(self.problem.output, "residual_periods", 5.0))
        return free_vibration(self.planning.arm, q, qd, periods)

    @cached_property
    def second_order(self) -> JacobiCheck:
        """Jacobi's condition along the trajectory (:mod:`flexbvp.solvers.conjugate_points`).

        States fixed at ``tf`` (``final:``) enter as perturbations that vanish there.
        """
        ocp = self.planning.ocp
        R_scale = self.R_scale

        def jacobian(t):
            y = self.y(t)
            if not np.all(np.isfinite(y)):
                raise ValueError("the trajectory has non-finite values")
            return ocp.rhs_jacobian(t, y, R_scale)

        try:
            return jacobi_check(self.mesh, jacobian, fixed=list(ocp.final))
        except (ValueError, FlexbvpError) as error:
            # a failed solve's iterate may leave the workspace or hold non-finite values
            return JacobiCheck.not_available(str(error))

    @cached_property
    def warnings(self) -> list[str]:
        """What a user must see about this result (also printed on stderr by the CLI)."""
        s = self.samples
        notes = list(self.extra_warnings)
        arm = self.planning.arm
        if self.planning.projection.changed:
            notes.append(self.planning.projection.describe())
        for index, (props, block) in enumerate(
            zip(arm.properties, arm.elastic_slices(), strict=True), start=1
        ):
            if not props.flexible:
                continue
            tip = np.max(np.abs(s["phi"][block].T @ props.tip_value))
            if tip > _DEFLECTION_FRACTION * props.length:
                notes.append(
                    f"link {index}: tip deflection reaches {tip:.3g} m, "
                    f"{100 * tip / props.length:.1f} % of its "
                    f"length; beyond about 5 % the linear small-deflection model is not accurate"
                )
            first = props.natural_frequencies[0]
            rate = float(np.max(np.abs(s["link_rates"][index - 1])))
            # a stiffened link has no centrifugal softening to exploit
            if rate > _RATE_FRACTION * first and not props.geometric_stiffening:
                notes.append(
                    f"link {index} turns at up to {rate:.3g} rad/s, above half its first natural "
                    f"frequency ({first:.3g} rad/s): there the linear model's centrifugal "
                    "softening is not physical and the planned motion may exploit it; check the "
                    "result with a geometrically exact model (flexbvp verify)"
                )
        estimate = self.stiffening_estimate
        if estimate is not None and "stiffened_max_tip_deflection" in estimate:
            notes.append(
                "with geometric stiffening (docs/model.md) the same joint motion deflects the tip "
                f"by up to {estimate['stiffened_max_tip_deflection']:.3g} m, "
                f"{estimate['ratio']:.3g} times the planned "
                f"{estimate['planned_max_tip_deflection']:.3g} m: plan with "
                "geometric_stiffening: true, and check with flexbvp verify"
            )
        cost = self.cost
        if cost["total"] > 0 and cost["control"] > _CONTROL_SHARE * cost["total"]:
            notes.append(
                f"the control term u^T R u is {100 * cost['control'] / cost['total']:.0f} % of the "
                "cost: R is not small enough to leave the objective alone"
            )
        check = self.second_order
        if check.conjugate_point is not None or (self.success and not check.checked):
            notes.append(check.describe())
        if not self.success:
            notes.append(f"the solver did not converge: {self.message}")
        return notes

    @cached_property
    def stiffening_estimate(self) -> dict | None:
        """How far to trust a plan made without geometric stiffening (docs/outputs.md).

        ``None`` unless some flexible link without stiffening turns faster than half its first
        natural frequency (the warning above); then the tip deflection of the stiffened model
        along the same joint motion, by a forward simulation of its elastic coordinates
        (:func:`flexbvp.model.prescribed.stiffened_tip_deflection`).
        """
        s = self.samples
        arm = self.planning.arm
        fast = [
            index
            for index, props in enumerate(arm.properties, start=1)
            if props.flexible
            and not props.geometric_stiffening
            and np.max(np.abs(s["link_rates"][index - 1]))
            > _RATE_FRACTION * props.natural_frequencies[0]
        ]
        if not fast:
            return None
        from .model.prescribed import stiffened_tip_deflection

        planned = float(np.max(s["tip_deflection"]))
        estimate = {"links": fast, "planned_max_tip_deflection": planned}
        try:
            stiffened = stiffened_tip_deflection(
                self.problem.robot, s["t"], s["theta"], s["phi"][:, 0], s["phi_dot"][:, 0]
            )
        except (RuntimeError, np.linalg.LinAlgError) as error:
            estimate["not_available"] = str(error)
            return estimate
        peak = float(np.max(stiffened))
        estimate["stiffened_max_tip_deflection"] = peak
        estimate["ratio"] = peak / planned if planned > 0 else None
        return estimate

    def summary(self) -> dict:
        """The content of ``summary.json``."""
        return {
            "name": self.problem.name,
            "success": self.success,
            "message": self.message,
            "method": self.stats.method,
            "flexbvp_version": __version__,
            "objective": self.problem.objective.kind,
            "t_final": self.t_final,
            "cost": self.cost,
            "metrics": self.metrics,
            "solver": self.stats.to_dict(),
            "initial_projection": self.planning.projection.to_dict(),
            "second_order": self.second_order.to_dict(),
            "warnings": self.warnings,
            "stiffening_estimate": self.stiffening_estimate,
            "R_scale": self.R_scale,
            "extremals": self.extremals,
            "columns": column_units(self.trajectory_header(), self.planning.ocp.layout),
        }

    def trajectory_header(self) -> list[str]:
        """The column names of ``trajectory.csv``."""
        lay = self.planning.ocp.layout
        n, r, nu, N = lay.n, lay.r, len(lay.redundant), lay.N
        header = ["t"]
        header += [f"theta_{i}" for i in range(1, n + 1)] + [
            f"theta_dot_{i}" for i in range(1, n + 1)
        ]
        header += [f"phi_{i}" for i in range(1, r + 1)] + [f"phi_dot_{i}" for i in range(1, r + 1)]
        header += [f"u_{i}" for i in range(1, nu + 1)] + [f"tau_{i}" for i in range(1, n + 1)]
        header += list(TIP_COLUMNS)
        header += [f"lambda_{i}" for i in range(1, N + 1)]
        return header

    def trajectory_table(self, points: int = 401) -> tuple[list[str], np.ndarray]:
        """Header and rows of ``trajectory.csv`` on ``points`` uniform times."""
        s = self.evaluate(np.linspace(0.0, self.t_final, points))
        columns = [
            s["t"][None],
            s["theta"],
            s["theta_dot"],
            s["phi"],
            s["phi_dot"],
            s["u"],
            s["tau"],
            s["tip_elastic"],
            s["tip_rigid"],
            s["tip_deflection"][None],
            s["tracking_error"][None],
            s["lambda"],
        ]
        return self.trajectory_header(), np.vstack(columns).T

    def __repr__(self) -> str:
        state = "converged" if self.success else "NOT converged"
        return (
            f"<Solution {self.problem.name!r}: {state}, cost {self.cost['total']:.6g}, "
            f"method {self.stats.method}>"
        )

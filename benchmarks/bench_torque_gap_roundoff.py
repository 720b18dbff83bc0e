"""The round-off a torque limit's barrier puts into the boundary-value right-hand side.

    python benchmarks/bench_torque_gap_roundoff.py [--bounds 0.3,0.25] [--out FILE]

Problem 1 (``paper-deflection``) with ``limits.torque: [null, B]`` (``|tau_2| <= B`` N m),
solved by ``flexbvp.solve`` with default settings; on its plan (the smoothing's target eps and
the final mesh), the right-hand side is evaluated with the limited torque's affine form
``tau_2 = a(x) u + c(x)`` formed two ways:

- **double**: ``M``, ``d`` and the reduced system from the double generated code, solved by
  LAPACK, ``a = M_1 P`` and ``c = M_1 p0 + d_1`` in double (how flexbvp formed them before
  the long-double form);
- **long double**: ``flexbvp.ocp.limits.LimitedProblem._limited_torques`` (the generated
  ``extended_dynamics`` and ``extended_kinematics_<tip>``, a refined solve in long double).

Per way: the largest difference of ``c`` from the long-double one at the nodes and midpoints
(N m); the largest difference of the costates' right-hand side from the long-double form's,
unscaled and in parts of the auto scale, with the time where it is largest (the double
form's round-off, to within the long double's); and the round-off of the form's own
right-hand side, the part of ``fun(y + d) - fun(y)`` that the Jacobian does not explain for
relative perturbations ``d`` of ``2^-50`` with random signs, in parts of the scale, and for
``2^-36``, what ``flexbvp.solvers.smoothing.round_off_scale`` measures (next to the crossing
below the right-hand side's curvature is larger there than its round-off); and ``t_cross``, where
``a`` changes sign on an active arc (the margin below 1e-3 of the bound), the instant the
round-off was traced to (docs/solver.md, "The elbow's torque"). Collocation's residual test
cannot pass below a component's round-off: that round-off is the floor a polish to
``solver.tol`` (1e-6) meets.

Written to ``benchmarks/results/torque_gap_roundoff.md`` by default (``--out``).
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "torque_gap_roundoff.md"


def double_torques(ocp, t, x, joints, jets, P, p0, points):
    """``a``, ``c`` at ``x[:, points]`` formed in double from the double generated code (the
    replaced way, kept here to measure against)."""
    from flexbvp.ocp.problem import _points_first

    lay = ocp.layout
    x, P, p0 = x[:, points], P[points], p0[points]
    q, qd = ocp.split(x)
    mass, forcing = ocp.arm.dynamics(q, qd)
    M1 = np.zeros((points.size, len(joints), lay.nq))
    M1[:, :, : lay.arm_nq] = _points_first(mass)[:, joints, :]
    A = M1 @ P
    tau0 = np.einsum("mtq,mq->mt", M1, p0) + _points_first(forcing)[:, joints]
    return A, tau0


def round_off(ocp, t, y, scale, power=50):
    """The unexplained part of a right-hand side perturbed by ``2^-power`` per component and
    point."""
    signs = np.random.default_rng(0).choice([-1.0, 1.0], size=y.shape)
    step = signs * np.maximum(np.abs(y), scale[:, None]) * 2.0**-power
    with np.errstate(all="ignore"):
        base = ocp.rhs(t, y)
        moved = ocp.rhs(t, y + step)
        jac = ocp.rhs_jacobian(t, y)
        unexplained = np.abs(moved - base - np.einsum("ijm,jm->im", jac, step))
    return np.where(np.isfinite(unexplained), unexplained, 0.0)


def measure(bound: float) -> list[str]:
    from flexbvp import load_example, solve
    from flexbvp.config.schema import Limits
    from flexbvp.ocp.limits import LimitedProblem
    from flexbvp.solvers.continuation_records import auto_scale

    problem = dataclasses.replace(
        load_example("paper-deflection"), limits=Limits(torque=(None, bound))
    )
    solution = solve(problem)
    ocp = solution.ocp
    t_mesh, y_mesh = solution.mesh, solution.y_mesh
    t = np.concatenate([t_mesh, 0.5 * (t_mesh[1:] + t_mesh[:-1])])
    y = np.hstack([y_mesh, 0.5 * (y_mesh[:, 1:] + y_mesh[:, :-1])])
    order = np.argsort(t)
    t, y = t[order], y[:, order]
    N = ocp.layout.N
    scale = auto_scale(y_mesh)
    extended = LimitedProblem._limited_torques
    rows, offsets, right_hand_sides = [], {}, {}
    for name, form in (("long double", extended), ("double", double_torques)):
        LimitedProblem._limited_torques = form
        try:
            law = ocp._law(t, y, 1.0)
            E, e_z, e_u, offset, jets = ocp._system_and_jets(t, y[:N])
            lay = ocp.layout
            m = t.size
            P = np.zeros((m, lay.nq, lay.controls))
            P[:, lay.u_columns, np.arange(lay.controls)] = 1.0
            P[:, lay.z_columns] = -np.linalg.solve(e_z, e_u)
            p0 = np.zeros((m, lay.nq))
            p0[:, lay.z_columns] = -np.linalg.solve(e_z, offset[..., None])[..., 0]
            A, c = form(ocp, t, y[:N], [1], jets, P, p0, np.arange(m))
            offsets[name] = c[:, 0]
            right_hand_sides[name] = ocp.rhs(t, y)[N:]
            noise = round_off(ocp, t, y, scale)[N:] / scale[N:, None]
            coarse = round_off(ocp, t, y, scale, 36)[N:] / scale[N:, None]
        finally:
            LimitedProblem._limited_torques = extended
        apart = np.abs(right_hand_sides[name] - right_hand_sides["long double"])
        relative = apart / scale[N:, None]
        worst = np.unravel_index(np.argmax(relative), relative.shape)
        margin = bound - np.abs(law.values[:, 0])
        on_arc = margin < 1e-3 * bound
        sign = np.sign(A[:, 0, 0])
        crossing = np.flatnonzero(on_arc[1:] & on_arc[:-1] & (sign[1:] != sign[:-1]))
        t_cross = ", ".join(f"{t[i]:.4f}" for i in crossing) or "none"
        difference = float(np.max(np.abs(c[:, 0] - offsets["long double"])))
        rows.append(
            f"| {bound:g} | {name} | {difference:.1e} | {float(np.max(apart)):.1e} | "
            f"{float(relative[worst]):.1e} | {float(t[worst[1]]):.4f} | "
            f"{float(np.max(noise)):.1e} | {float(t[np.argmax(np.max(noise, 0))]):.4f} | "
            f"{float(np.max(coarse)):.1e} | {t_cross} |"
        )
    eps = (solution.smoothing or {}).get("reached")
    print(f"{bound:g} N m: converged {solution.success}, eps {eps}, {t.size} points")
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bounds", default="0.3,0.25")
    parser.add_argument("--out", default=str(RESULTS))
    args = parser.parse_args(argv)
    bounds = [float(b) for b in args.bounds.split(",") if b.strip()]
    command = "python benchmarks/bench_torque_gap_roundoff.py" + (
        f" --bounds {args.bounds}" if argv else ""
    )
    lines = [
        "# The round-off of the torque limit's barrier in the right-hand side (|tau_2| <= B)",
        "",
        f"`{command}`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; "
        f"Python {platform.python_version()}, NumPy {np.__version__}, "
        f"long double of {np.finfo(np.longdouble).nmant + 1} bits of mantissa.",
        "",
        "Per bound: the plan of `flexbvp.solve` (default settings, with the long-double form) "
        "at eps = 1e-7, its final mesh's nodes and midpoints; its right-hand side with `a`, `c` "
        "formed in long double and in double. `c` vs long double: the largest difference of "
        "`c` (N m). Costates' right-hand side vs long double: the largest difference, unscaled "
        "and in parts of the auto scale (collocation's residual test at `tol` cannot pass "
        "below it). Own round-off: the unexplained part of the right-hand side perturbed by "
        "2^-50, in parts of the scale; at 2^-36 (what `round_off_scale` measures), where the "
        "right-hand side's curvature next to the crossing dominates it.",
        "",
        "| bound (N m) | form of a, c | c vs long double (N m) | costates' rhs vs long double "
        "| in parts of the scale | at t (s) | own round-off (parts of the scale) | at t (s) "
        "| at 2^-36 | a changes sign on the arc at t (s) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for bound in bounds:
        lines += measure(bound)
        print(lines[-2], lines[-1], sep="\n", flush=True)
    Path(args.out).write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

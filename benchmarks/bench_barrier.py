"""The control law under torque limits: the vector law against the scalar one, and against an
earlier commit's vector law, per 10^4 points.

    python benchmarks/bench_barrier.py [--commit 78d1a09] [--repeats 7] [--output FILE]

The vector law (``flexbvp.solvers.affine_barrier.affine_barrier_control_vector``) runs at every
right-hand-side evaluation of a boundary problem with torque limits and two or more controls
(on a path in s, ``u = [u_arm, s_ddot]``). The problems here have the minimum-time example's
shape (``flexbvp example minimum-time``): ``nu = 2``, the two torque limits ``|tau| <= (80,
5)`` N m, ``W = 2 R`` with ``R = 1e-4``, each torque's rows ``a_k`` of that example's sizes
(drawn about those met in its solve: ``tau_1`` moves with ``u_arm``, ``tau_2`` mostly with
``s_ddot``; the torques' offsets some N m; the rows' condition about 100), the law without
limits placed so that its torques fall inside the limits (``loose``) or out to twice the bound
(``tight``: three points in four beyond a bound, one in four beyond both). Each case is timed in
one call of 10^4 points and in 40 calls of 250 (the size of a call inside a collocation
solve: the cost of a call is then mostly its fixed part), by process time, the earlier
commit's law (``git show COMMIT:flexbvp/solvers/...``, imported from a temporary folder) and
this tree's alternately, the median of ``--repeats``. Each timed run asserts that every point
has its control; the two laws' answers are compared (largest relative difference of ``u`` and
of the gaps). The scalar law (``affine_barrier_control``) is timed on the same points with
``u_arm`` alone. Writes a Markdown table to ``--output`` (default: print only).
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from flexbvp.solvers.affine_barrier import affine_barrier_control_vector  # noqa: E402
from flexbvp.solvers.constraints import affine_barrier_control  # noqa: E402

BOUNDS = np.array([80.0, 5.0])
CASES = {"loose": (0.7, 1e-2), "tight": (2.0, 1e-6), "tight, eps 1e-9": (2.0, 1e-9)}


def problem(m: int, reach: float, seed: int):
    """``(W, g, a, c)`` for ``m`` points: the law without limits has torques uniform in
    ``reach`` times the bounds."""
    rng = np.random.default_rng(seed)
    W = 2e-4 * np.eye(2)
    a = np.empty((m, 2, 2))
    a[:, 0] = rng.normal([1.0, -2e-3], [0.2, 1e-3], (m, 2))
    a[:, 1] = rng.normal([-0.01, 8e-3], [0.03, 5e-3], (m, 2))
    # the rows kept off parallel (condition below about 10^3): where they are parallel to
    # round-off, both limits active leave gaps below the round-off of u, which neither law
    # resolves (a point without a control, in both)
    a[:, 1, 1] = np.where(a[:, 1, 1] < 0, -1.0, 1.0) * np.maximum(np.abs(a[:, 1, 1]), 2e-3)
    c = rng.normal(0.0, 1.0, (m, 2)) * [15.0, 2.0]
    torques = rng.uniform(-reach, reach, (m, 2)) * BOUNDS
    unconstrained = np.linalg.solve(a, (torques - c)[..., None])[..., 0]
    g = -unconstrained @ W
    return W, g, a, c


def earlier_law(commit: str, folder: Path):
    """The vector law of ``commit``, imported from ``folder``."""
    package = folder / "barrier_before"
    package.mkdir()
    (package / "__init__.py").write_text("")
    for name in ("affine_barrier.py", "constraints.py"):
        text = subprocess.run(
            ["git", "show", f"{commit}:flexbvp/solvers/{name}"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        (package / name).write_text(text)
    sys.path.insert(0, str(folder))
    module = importlib.import_module("barrier_before.affine_barrier")
    return module.affine_barrier_control_vector


def timed(law, batches, eps, every: bool = True) -> tuple[float, list]:
    """Process time of the law over every batch, and its answers; with ``every``, asserts
    that every point has its control (every problem here has a feasible set with interior)."""
    started = time.process_time()
    answers = [law(W, g, a, c, -BOUNDS, BOUNDS, eps) for W, g, a, c in batches]
    spent = time.process_time() - started
    if every:
        for u, _, _ in answers:
            assert np.all(np.isfinite(u)), "a point without its control"
    return spent, answers


def missing(answers) -> int:
    """The points without a control (NaN)."""
    return sum(int(np.sum(np.isnan(u[:, 0]))) for u, _, _ in answers)


def scalar(batches, eps):
    def law(W, g, a, c, lower, upper, eps):
        u, low, high = affine_barrier_control(W[0, 0], g[:, 0], a[..., 0], c, lower, upper, eps)
        return u[:, None], low, high

    return timed(law, batches, eps, every=False)[0]  # u_arm alone may have no feasible value


def difference(ours, theirs) -> tuple[float, float]:
    """The largest relative differences of ``u`` and of the gaps, where both laws have one."""
    du = dgap = 0.0
    for (u1, low1, high1), (u2, low2, high2) in zip(ours, theirs, strict=True):
        both = ~np.isnan(u2[:, 0])
        du = max(du, float(np.max(np.abs(u1 - u2)[both] / np.abs(u2[both]), initial=0.0)))
        for x, y in ((low1, low2), (high1, high2)):
            dgap = max(dgap, float(np.max(np.abs(x - y)[both] / np.abs(y[both]), initial=0.0)))
    return du, dgap


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--commit", default="78d1a09")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--output", type=Path)
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        before = earlier_law(args.commit, Path(folder))
        for case, (reach, eps) in CASES.items():
            for calls, m in ((1, 10_000), (40, 250)):
                batches = [problem(m, reach, seed) for seed in range(calls)]
                times = {"before": [], "after": [], "scalar": []}
                for _ in range(args.repeats):  # alternately, so that the load hits both
                    spent, theirs = timed(before, batches, eps, every=False)
                    times["before"].append(spent)
                    spent, ours = timed(affine_barrier_control_vector, batches, eps)
                    times["after"].append(spent)
                    times["scalar"].append(scalar(batches, eps))
                per = {k: 1e3 * statistics.median(v) / (calls * m / 1e4) for k, v in times.items()}
                ratios = [b / a for b, a in zip(times["before"], times["after"], strict=True)]
                du, dgap = difference(ours, theirs)
                ratio = statistics.median(ratios)
                rows.append((case, eps, f"{calls} x {m}", per, ratio, du, dgap, missing(theirs)))
                print(rows[-1], flush=True)
    command = "python benchmarks/bench_barrier.py" + (
        f" --commit {args.commit}" if args.commit != "78d1a09" else ""
    )
    date = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        "# The control law under torque limits: vector against scalar, before and after",
        "",
        f"`{command}`, {date}, {args.repeats} repeats, process time (median), Python "
        f"{sys.version.split()[0]}, numpy {np.__version__}.",
        "",
        "ms per 10^4 points. `before`: the vector law of commit "
        f"`{args.commit}`; `after`: this tree's; `ratio`: before / after, the median of the "
        "ratios of runs timed one after the other; `scalar`: the scalar law on the same points "
        "with `u_arm` alone. `du`, `dgap`: the largest relative difference of the two vector "
        "laws' `u` and gaps where both have one; `before NaN`: the points the earlier law "
        "returned without a control (every problem here has a feasible set with interior; "
        "this tree's law has one at every point, which the benchmark asserts).",
        "",
        "| case | eps | calls x points | before | after | ratio | after / scalar | scalar "
        "| du | dgap | before NaN |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for case, eps, size, per, ratio, du, dgap, nan in rows:
        lines.append(
            f"| {case} | {eps:g} | {size} | {per['before']:.1f} | {per['after']:.1f} | "
            f"{ratio:.2f} | {per['after'] / per['scalar']:.2f} | {per['scalar']:.1f} | "
            f"{du:.1e} | {dgap:.1e} | {nan} |"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    if args.output:
        args.output.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""
A sweep and its heat map
========================

Problem 2 of the paper (minimum joint velocities) solved on a grid of two fields: the final
time ``task.t_final`` and the payload's mass ``robot.payload.mass``. Each point is a full solve
into its own output folder, started from a converged neighbour where there is one, and one row
of ``results.csv`` (see the sweep reference). Two worker processes of a local pool solve the
points here; ``run_sweep(..., scheduler="tcp://HOST:PORT")`` would use a Dask cluster.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from flexbvp.sweep import parse_sweep, run_sweep

sweep = parse_sweep(
    {
        "name": "t-final-and-payload",
        "base": "paper-joint-velocity",  # a built-in example, or a problem file beside `folder`
        "vary": {
            "task.t_final": [1.5, 2.0, 2.5],  # s
            "robot.payload.mass": [0.0, 0.05],  # kg
        },
        "mode": "grid",  # every combination: 3 x 2 points
    },
    folder=".",
)

out = Path(tempfile.mkdtemp()) / "sweep"  # any new folder; run again, it resumes
done = run_sweep(sweep, out, workers=2)
print(f"{done.converged} of {done.total} points converged")

# %%
# The table, one row per point, as ``results.csv`` holds it.

for row in done.rows:
    print(
        f"t_final {row['task.t_final']:>4} s, payload {row['robot.payload.mass']:>4} kg: "
        f"J2 = {float(row['J_joint_velocity']):.4f}, J1 = {float(row['J_deflection']):.3g}, "
        f"converged {row['success']}"
    )

# %%
# The heat maps, one value per point of the grid. The tip travels further along
# ``x = 2 cos(t)`` in a longer time, so ``J2`` grows with ``t_final``; the payload does not
# change it at all, since the joint-velocity optimum does not depend on the arm's dynamics. The
# same motion deflects a loaded link more, though: ``J1`` of these plans grows with the payload.

t_finals = sorted({float(row["task.t_final"]) for row in done.rows})
masses = sorted({float(row["robot.payload.mass"]) for row in done.rows})

fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), layout="constrained")
for axis, metric in zip(axes, ("J_joint_velocity", "J_deflection"), strict=True):
    grid = np.full((len(masses), len(t_finals)), np.nan)  # a point that failed stays blank
    for row in done.rows:
        i = masses.index(float(row["robot.payload.mass"]))
        grid[i, t_finals.index(float(row["task.t_final"]))] = float(row[metric])
    image = axis.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
    for (i, j), value in np.ndenumerate(grid):
        axis.text(j, i, f"{value:.3g}", ha="center", va="center", color="white")
    axis.set_xticks(range(len(t_finals)), [f"{value:g}" for value in t_finals])
    axis.set_yticks(range(len(masses)), [f"{value:g}" for value in masses])
    axis.set(xlabel="task.t_final (s)", ylabel="robot.payload.mass (kg)", title=metric)
    fig.colorbar(image, ax=axis)

# %%
# The sweep draws the same kind of figure itself, one per metric, into ``OUT/figures/``:

print(sorted(path.name for path in (out / "figures").glob("*.png")))

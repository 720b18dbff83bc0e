"""
A plan replayed by ``flexbvp verify``
=====================================

The planner's beam is linear and has two modes; its optimum may lean on what that model gets
wrong. ``flexbvp verify OUT`` drives an independent, geometrically exact model of the same arm
(Exudyn, the ``verify`` extra: ``pip install "flexbvp[verify]"``) with the planned joint angles
and sets its tip deflection and torques against the plan's. Here problem 1 of the paper is
planned, written to an output folder, and replayed through the library function that the
command calls, ``flexbvp.verify.verify``.
"""

import csv
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from flexbvp import load_example, solve, write_output
from flexbvp.verify import verify

solution = solve(load_example("paper-deflection"))
out = write_output(solution, Path(tempfile.mkdtemp()) / "p1", plots=False)

# the same as `flexbvp verify OUT`: writes OUT/verify/ and returns verify.json's content
report = verify(out, plots=False)
print(f"planned max tip deflection  {1e3 * report['planned_max_tip_deflection']:.1f} mm")
print(f"replayed max tip deflection {1e3 * report['replayed_max_tip_deflection']:.1f} mm")
print(f"residual vibration, plan    {1e3 * report['planned_residual_tip_deflection']:.1f} mm")
print(f"residual vibration, replay  {1e3 * report['replayed_residual_tip_deflection']:.1f} mm")

# %%
# The replay's samples are in ``OUT/verify/replay.csv``. Its tip deflection is larger than the
# plan's: the geometrically exact beam stiffens as it turns instead of softening, so the plan's
# motion, tuned to the linear model, no longer cancels the vibration (the model reference and
# the verify reference say more, and ``geometric_stiffening: true`` plans with that effect).

with open(out / "verify" / "replay.csv", newline="") as file:
    replay = list(csv.DictReader(file))
t_replay = np.array([float(row["t"]) for row in replay])
deflection_replay = np.array([float(row["tip_deflection"]) for row in replay])
t_plan = solution.samples["t"]

fig, axis = plt.subplots(figsize=(8, 3.5), layout="constrained")
axis.plot(t_plan, 1e3 * solution.samples["tip_deflection"], label="plan (linear model)")
inside = t_replay <= solution.t_final
axis.plot(t_replay[inside], 1e3 * deflection_replay[inside], label="replay (Exudyn)")
axis.set(xlabel="t (s)", ylabel="tip deflection (mm)", title="the plan and its replay")
axis.legend()

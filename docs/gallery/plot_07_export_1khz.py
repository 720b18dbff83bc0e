"""
A plan at a controller's rate
=============================

A drive takes its set-points at 1 kHz; ``trajectory.csv`` has 401 rows. The solver's
interpolant (``Solution.evaluate``) gives every quantity at any time of ``[0, t_final]``, so the
plan is sampled here at 1 kHz, straight from it (never resampled from the 401 rows), and
written as a CSV of every joint's angle, rate, acceleration and torque.
"""

import csv
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from flexbvp import load_example, solve

solution = solve(load_example("paper-deflection"))

rate = 1000.0  # Hz
t = np.linspace(0.0, solution.t_final, round(solution.t_final * rate) + 1)
state = solution.evaluate(t)
joints = state["theta"].shape[0]
# qdd holds the joints' accelerations, then the elastic coordinates'; the dependent joint's
# come from the task constraint, not from differencing the angles
acceleration = state["qdd"][:joints]

columns = {"time_from_start": t}
for j in range(joints):
    columns[f"theta_{j + 1}"] = state["theta"][j]
    columns[f"theta_dot_{j + 1}"] = state["theta_dot"][j]
    columns[f"theta_ddot_{j + 1}"] = acceleration[j]
    columns[f"tau_{j + 1}"] = state["tau"][j]

path = Path(tempfile.mkdtemp()) / "setpoints-1kHz.csv"
with open(path, "w", newline="") as file:
    writer = csv.writer(file)
    writer.writerow(columns)
    writer.writerows(zip(*(values.tolist() for values in columns.values()), strict=True))
print(f"{len(t)} rows at {rate:g} Hz -> {path.name}")
print(path.read_text().splitlines()[0])

# %%
# A check of the accelerations: the central differences of the sampled rates agree with them
# to the order of ``h**2`` (here ``h = 1 ms``): halving ``h`` divides the difference by
# four, as it should if the accelerations are those the rates integrate.

h = 1.0 / rate
differenced = (state["theta_dot"][:, 2:] - state["theta_dot"][:, :-2]) / (2 * h)
difference = np.max(np.abs(differenced - acceleration[:, 1:-1]))
print(
    f"largest |difference| {difference:.2e} rad/s², of accelerations up to "
    f"{np.max(np.abs(acceleration)):.0f} rad/s²; at half the step it is a quarter"
)

# %%
# The set-points of both joints.

fig, axes = plt.subplots(2, 2, figsize=(10, 6), layout="constrained", sharex=True)
for label, values, axis in zip(
    ("angle (rad)", "rate (rad/s)", "acceleration (rad/s²)", "torque (N m)"),
    (state["theta"], state["theta_dot"], acceleration, state["tau"]),
    axes.flat,
    strict=True,
):
    for j in range(joints):
        axis.plot(t, values[j], label=f"joint {j + 1}")
    axis.set(ylabel=label)
for axis in axes[1]:
    axis.set(xlabel="time_from_start (s)")
axes[0, 0].legend()

# %%
# From the command line, an output folder gives the same rows (and the elastic coordinates, the
# tip and the accuracy of the interpolant in the file) without Python::
#
#     flexbvp solve -o results/p1
#     flexbvp export results/p1 --rate 1000 -o plan.csv        # or --format json|mat|npz

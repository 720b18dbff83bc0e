"""
The paper's two problems, side by side
=======================================

The same two-link arm (link 1 rigid, link 2 flexible) follows the same tip path
``x = 2 cos(t)`` for 2 s, planned twice: for the smallest elastic deflection (problem 1,
``J1``) and for the smallest joint velocities (problem 2, ``J2``). Each objective buys its
optimum at the price of the other.
"""

import matplotlib.pyplot as plt
import numpy as np

from flexbvp import load_example, solve

problems = ("paper-deflection", "paper-joint-velocity")
solutions = {name: solve(load_example(name)) for name in problems}

for name, solution in solutions.items():
    print(
        f"{name}: converged {solution.success}, J1 = {solution.metrics['J_deflection']:.4g}, "
        f"J2 = {solution.metrics['J_joint_velocity']:.4g}"
    )

# %%
# The trajectories from the solver's interpolant: joint angles, and the tip's elastic
# deflection that problem 1 keeps small.

t = np.linspace(0.0, 2.0, 401)
fig, axes = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
for name, solution in solutions.items():
    state = solution.evaluate(t)
    for joint, angle in enumerate(state["theta"], start=1):
        axes[0].plot(t, angle, label=f"{name}: theta_{joint}")
    axes[1].plot(t, 1e3 * state["tip_deflection"], label=name)
axes[0].set(xlabel="t (s)", ylabel="joint angle (rad)", title="joint angles")
axes[1].set(xlabel="t (s)", ylabel="tip deflection (mm)", title="elastic tip deflection")
axes[0].legend(fontsize="small")
axes[1].legend(fontsize="small")

# %%
# Each objective against the other: problem 1 has a far smaller ``J1`` and problem 2 a far
# smaller ``J2`` (the paper's 0.0959).

fig, axes = plt.subplots(1, 2, figsize=(8, 3.5), layout="constrained")
names = list(solutions)
for axis, metric in zip(axes, ("J_deflection", "J_joint_velocity"), strict=True):
    axis.bar(names, [solutions[name].metrics[metric] for name in names], color=["C0", "C1"])
    axis.set(yscale="log", title=metric)

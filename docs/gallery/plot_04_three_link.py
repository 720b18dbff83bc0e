"""
A three-link arm
================

A rigid link followed by two flexible links, the tip on a circle in ``x`` and ``y``: two task
coordinates for three joints, so one joint is redundant. The example ``three-link`` plans it
for the smallest elastic deflection at ``R = 1e-3``.
"""

from flexbvp import load_example, solve
from flexbvp.plots import draw_figure

problem = load_example("three-link")
solution = solve(problem)
print(
    f"converged: {solution.success} ({solution.stats.method}), "
    f"J1 = {solution.metrics['J_deflection']:.4g}, "
    f"max tip deflection {1e3 * solution.metrics['max_tip_deflection']:.2f} mm, "
    f"max tracking error {solution.metrics['max_tracking_error']:.1e} m"
)

# %%
# Stick figures of the arm along the path, the flexible links in their deflected shape
# (magnified, as the figure says).

configurations = draw_figure(solution, "configurations")

# %%
# The joint angles and rates.

joints = draw_figure(solution, "joints")

"""
Rest to rest, and the residual vibration
========================================

The paper's arm moves its tip from ``x = 2`` to ``1.5`` m in 4 s and must arrive at rest: the
example ``rest-to-rest`` prescribes the joint rates and the elastic coordinates at ``t_final``.
After ``t_final`` the joints are held, and what the link still does is its residual vibration
(``Solution.residual``, the locked arm's free vibration).
"""

import matplotlib.pyplot as plt

from flexbvp import load_example, solve
from flexbvp.plots import draw_figure

solution = solve(load_example("rest-to-rest"))
residual = solution.residual
print(f"converged: {solution.success}, J1 = {solution.metrics['J_deflection']:.4g}")
print(
    f"largest tip deflection after t_final: {residual.largest:.3g} m "
    f"(slowest period of the held arm {residual.period:.2f} s)"
)

# %%
# The figure ``flexbvp solve`` writes as ``figures/residual_vibration.png``: the tip deflection
# during the motion and after it, with the joints held.

figure = draw_figure(solution, "residual_vibration")

# %%
# The same from the numbers: the motion's tip deflection, then the free vibration.

state = solution.samples
fig, axis = plt.subplots(figsize=(8, 3.5), layout="constrained")
axis.plot(state["t"], 1e3 * state["tip_deflection"], label="planned motion")
axis.plot(solution.t_final + residual.t, 1e3 * residual.tip_deflection, label="joints held")
axis.axvline(solution.t_final, color="grey", lw=0.8)
axis.set(xlabel="t (s)", ylabel="tip deflection (mm)")
axis.legend()

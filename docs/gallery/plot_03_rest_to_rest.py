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
# Against a plan that does not end at rest: problem 1 of the paper ends with its joints still
# turning, and stopping them there leaves the link ringing.

moving = solve(load_example("paper-deflection"))
print(f"problem 1: largest tip deflection after t_final {moving.residual.largest:.3g} m")

fig, axis = plt.subplots(figsize=(8, 3.5), layout="constrained")
for label, run in (("rest-to-rest", solution), ("problem 1 (ends moving)", moving)):
    during = run.samples
    after = run.residual
    line = axis.semilogy(during["t"], during["tip_deflection"], label=label)[0]
    axis.semilogy(run.t_final + after.t, after.tip_deflection, color=line.get_color(), ls="--")
axis.set(xlabel="t (s)", ylabel="tip deflection (m)", ylim=(1e-12, 1), title="dashed: joints held")
axis.legend()

"""
A payload and a softer link
===========================

Problem 1 of the paper changed in two ways a user would try: a 50 g payload at the tip, and a
flexible link of half the stiffness (Young's modulus 35.5 GPa instead of 71 GPa). A problem is
changed through its dictionary form (``Problem.to_dict``) and validated again by
``parse_problem``, with every check a problem file gets.
"""

import matplotlib.pyplot as plt
import numpy as np

from flexbvp import load_example, parse_problem, solve

base = load_example("paper-deflection").to_dict()

with_payload = base | {"name": "payload-50g"}
with_payload["robot"] = base["robot"] | {"payload": {"mass": 0.05, "inertia": 0.0}}

softer = base | {"name": "softer-link"}
links = [dict(link) for link in base["robot"]["links"]]
links[1]["youngs_modulus"] = links[1]["youngs_modulus"] / 2
softer["robot"] = base["robot"] | {"links": links}

problems = {"paper": base, "payload 50 g": with_payload, "E / 2": softer}
solutions = {label: solve(parse_problem(document)) for label, document in problems.items()}
for label, solution in solutions.items():
    m = solution.metrics
    print(
        f"{label:>13}: converged {solution.success}, J1 = {m['J_deflection']:.4g}, "
        f"max tip deflection {1e3 * m['max_tip_deflection']:.1f} mm, "
        f"max |tau| = {', '.join(f'{v:.1f}' for v in m['max_abs_torque'])} N m"
    )

# %%
# A heavier tip or a softer link deflects more on the same path, and the optimal motion
# changes to hold it back; the payload also asks more torque of the joints.

t = np.linspace(0.0, 2.0, 401)
fig, axes = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
for label, solution in solutions.items():
    state = solution.evaluate(t)
    axes[0].plot(t, 1e3 * state["tip_deflection"], label=label)
    axes[1].plot(t, state["tau"][0], label=label)
axes[0].set(xlabel="t (s)", ylabel="tip deflection (mm)", title="elastic tip deflection")
axes[1].set(xlabel="t (s)", ylabel="tau_1 (N m)", title="torque at joint 1")
axes[0].legend()

"""The figures of ``OUT/verify/``: the replay's tip deflection and joint torques over the plan's."""

from __future__ import annotations

from pathlib import Path

from ..plots.panels import DPI, Curve, draw_panel, new_figure, plain, save

#: The figures ``flexbvp verify`` writes, by file name.
VERIFY_FIGURES = ("tip_deflection.png", "joint_torques.png")


def draw_verify_figures(series: dict, folder: Path, name: str) -> list[Path]:
    """Write :data:`VERIFY_FIGURES` into ``folder`` from the series of the comparison."""
    t_final = series["t_final"]
    figure, axes = new_figure()
    ax = axes[0, 0]
    draw_panel(
        ax,
        [
            Curve(series["planned_model_t"], series["planned_model_deflection"], "plan", "-"),
            Curve(series["replay_t"], series["replay_deflection"], "replay (Exudyn, ANCF)", "--"),
        ],
        ylabel="tip deflection (m)",
        xlabel="t (s)",
    )
    ax.axvline(t_final, color="0.5", lw=0.8, ls=":")
    figure.suptitle(f"{plain(name)}: tip deflection, plan and replay (joints braked at t_final)")
    paths = [save(figure, folder / VERIFY_FIGURES[0], DPI)]

    torque = series["planned_torque"]
    figure, axes = new_figure(nrows=torque.shape[0])
    during = series["replay_t"] <= t_final
    for i, ax in enumerate(axes[:, 0]):
        draw_panel(
            ax,
            [
                Curve(series["t"], torque[i], "plan", "-"),
                Curve(
                    series["replay_t"][during], series["replay_torque"][i][during], "replay", "--"
                ),
            ],
            ylabel=f"tau_{i + 1} (N m)",
            xlabel="t (s)" if i == torque.shape[0] - 1 else None,
        )
    figure.suptitle(f"{plain(name)}: joint torques, plan and replay")
    paths.append(save(figure, folder / VERIFY_FIGURES[1], DPI))
    return paths

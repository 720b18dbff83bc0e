"""``flexbvp verify OUT``: a plan's joint motion replayed in an independent simulator.

The planned joint angles of an output folder (``trajectory.csv``, with the problem from
``config.resolved.yaml``) drive a geometrically exact model of the same arm in Exudyn
(:mod:`flexbvp.verify.exudyn_model`); the replay's tip deflection and joint torques are set
against the plan's, and the arm's residual vibration after the joints stop is measured in both.
The results go to ``OUT/verify/`` (docs/verify.md), staged and renamed into place like every
output folder (:mod:`flexbvp.output_folder`).
"""

from __future__ import annotations

import csv
import importlib.util
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..config import load_problem
from ..exceptions import ConfigError, FlexbvpError
from ..model.arm import Arm
from ..model.free_vibration import FreeVibration, braked_vibration
from ..model.prescribed import JointMotion
from ..output_folder import claimed
from ..rundata import load_run
from .exudyn_model import DEFAULT_ELEMENTS, replay

__all__ = ["DEFAULT_ELEMENTS", "INSTALL_HINT", "verify"]

INSTALL_HINT = (
    "flexbvp verify needs Exudyn, the optional extra 'verify': pip install 'flexbvp[verify]'"
)
#: How long the replay goes on after the plan ends, in periods of the lowest clamped frequency,
#: when the plan has no residual window (``output.residual_periods: 0``).
HOLD_PERIODS = 2.0
#: The range of ``--elements``.
ELEMENT_RANGE = (2, 64)


def exudyn_available() -> bool:
    return importlib.util.find_spec("exudyn") is not None


def _read_plan(folder: Path):
    run = load_run(folder)
    config = folder / "config.resolved.yaml"
    if not config.is_file():
        raise ConfigError([f"{folder}: not a flexbvp output folder (no config.resolved.yaml)"])
    problem = load_problem(config)
    return run, problem


def _hold_time(arm, t_final: float, braked: FreeVibration) -> float:
    """The replay's time after ``t_final``: the plan's residual window, so that both residual
    vibrations are measured over the same time (else :data:`HOLD_PERIODS`)."""
    if braked.t.size > 1:
        return float(braked.t[-1])
    lowest = [float(p.natural_frequencies[0]) for p in arm.properties if p.flexible]
    if not lowest:
        return 0.1 * t_final
    return HOLD_PERIODS * 2.0 * np.pi / min(lowest)


def _braked(arm, run, problem) -> FreeVibration:
    """The plan's residual vibration, from its state at ``tf`` (the table's last row), as the
    solve computed it for ``summary.json`` (:func:`flexbvp.model.free_vibration.braked_vibration`).
    """
    q = np.concatenate([run.series("theta")[:, -1], run.series("phi")[:, -1]])
    qd = np.concatenate([run.series("theta_dot")[:, -1], run.series("phi_dot")[:, -1]])
    return braked_vibration(arm, q, qd, float(problem.output.residual_periods))


def verify(
    folder,
    *,
    elements: int = DEFAULT_ELEMENTS,
    force: bool = False,
    plots: bool = True,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Replay the plan in ``folder`` and write ``folder/verify/``; returns ``verify.json``'s
    content.

    Raises
    ------
    FlexbvpError
        If Exudyn is not installed (:data:`INSTALL_HINT`).
    ConfigError
        If ``folder`` is not a readable output folder of ``flexbvp solve``.
    OutputLocationError
        If ``folder/verify`` exists (without ``force``) or cannot be written.
    """
    say = progress or (lambda message: None)
    if not exudyn_available():
        raise FlexbvpError(INSTALL_HINT)
    low, high = ELEMENT_RANGE
    if not low <= elements <= high:
        raise ConfigError([f"--elements must be from {low} to {high} (got {elements})"])
    folder = Path(folder)
    run, problem = _read_plan(folder)
    with claimed(folder / "verify", force=force, kind="verify", label="verify folder") as held:
        arm = Arm(problem.robot, progress)
        t = run.t
        theta = run.series("theta")
        phi, phi_dot = run.series("phi"), run.series("phi_dot")
        motion = JointMotion(t, theta)
        q0 = np.concatenate([theta[:, 0], phi[:, 0]])
        qd0 = np.concatenate([run.series("theta_dot")[:, 0], phi_dot[:, 0]])
        braked = _braked(arm, run, problem)
        hold = _hold_time(arm, motion.t_final, braked)
        say(f"replaying the plan in Exudyn ({elements} ANCF elements per flexible link)")
        replayed = replay(arm, motion, q0, qd0, hold, elements)
        result, series = _compare(arm, motion, run, replayed, hold, braked)
        (held.staging / "verify.json").write_text(
            json.dumps(result, indent=2) + "\n", encoding="utf-8"
        )
        _write_replay_table(held.staging / "replay.csv", series)
        if plots:
            from .figures import draw_verify_figures

            draw_verify_figures(series, held.staging, problem.name)
    say(f"verification written to {held.shown}")
    return result


def _compare(arm, motion, run, replayed, hold: float, braked) -> tuple[dict, dict]:
    t = run.t
    t_final = motion.t_final
    n = arm.num_joints
    # the replay's deflection is measured from the rigid tip of the prescribed angles, as the
    # plan's is (docs/outputs.md, tip_deflection)
    theta_replay = motion(replayed.t)[0]
    rigid = arm.kinematics(np.vstack([theta_replay, np.zeros((arm.num_elastic, replayed.t.size))]))
    replay_deflection = np.linalg.norm(replayed.tip - rigid["tip_rigid"], axis=0)
    during = replayed.t <= t_final * (1 + 1e-12)
    after = ~during
    planned = run.columns["tip_deflection"]
    replay_on_plan = np.interp(t, replayed.t[during], replay_deflection[during])
    difference = np.abs(replay_on_plan - planned)

    # the plan's own model once the joints are braked, as in summary.json (its residual window)
    model_t = np.concatenate([t, t_final + braked.t[1:]])
    planned_model = np.concatenate([planned, braked.tip_deflection[1:]])
    planned_residual = braked.largest

    planned_torque = run.series("tau")
    torque_on_plan = np.vstack(
        [_interp_finite(t, replayed.t, replayed.torque[i]) for i in range(n)]
    )
    valid = np.isfinite(torque_on_plan)
    torque_difference = [
        float(np.max(np.abs(torque_on_plan[i] - planned_torque[i])[valid[i]])) for i in range(n)
    ]
    planned_max_torque = [float(np.max(np.abs(planned_torque[i]))) for i in range(n)]
    replayed_max_torque = [float(np.nanmax(np.abs(replayed.torque[i][during]))) for i in range(n)]
    import exudyn

    result = {
        "name": run.summary.get("name"),
        "planned_max_tip_deflection": float(np.max(planned)),
        "replayed_max_tip_deflection": float(np.max(replay_deflection[during])),
        "max_tip_deflection_difference": float(np.max(difference)),
        "planned_max_abs_torque": planned_max_torque,
        "replayed_max_abs_torque": replayed_max_torque,
        "max_torque_difference": torque_difference,
        "relative_max_torque_difference": [
            d / p if p > 0 else None
            for d, p in zip(torque_difference, planned_max_torque, strict=True)
        ],
        "hold_time": hold,
        "planned_residual_tip_deflection": planned_residual,
        "replayed_residual_tip_deflection": float(np.max(replay_deflection[after]))
        if np.any(after)
        else 0.0,
        "replay": {
            "simulator": f"Exudyn {exudyn.__version__}",
            "elements_per_flexible_link": replayed.elements,
            "time_step": replayed.time_step,
            "newton_absolute_tolerance": replayed.newton_tolerance,
        },
        "units": {
            "deflection": "m",
            "torque": "N m",
            "time": "s",
        },
    }
    series = {
        "t": t,
        "planned_deflection": planned,
        "replay_t": replayed.t,
        "replay_deflection": replay_deflection,
        "replay_tip": replayed.tip,
        "planned_model_t": model_t,
        "planned_model_deflection": planned_model,
        "planned_torque": planned_torque,
        "replay_torque": replayed.torque,
        "t_final": t_final,
    }
    return result, series


def _write_replay_table(path: Path, series: dict) -> None:
    """``replay.csv``: the replay's samples (docs/verify.md)."""
    torque = series["replay_torque"]
    header = ["t", "tip_x", "tip_y", "tip_deflection"] + [
        f"tau_{i}" for i in range(1, torque.shape[0] + 1)
    ]
    rows = np.vstack(
        [series["replay_t"], series["replay_tip"], series["replay_deflection"], torque]
    ).T
    with open(path, "w", newline="", encoding="utf-8") as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        writer.writerows([[f"{v:.12g}" for v in row] for row in rows])


def _interp_finite(x, xp, fp) -> np.ndarray:
    """``np.interp`` over the finite samples of ``fp`` only."""
    keep = np.isfinite(fp)
    return np.interp(x, xp[keep], fp[keep], left=np.nan)

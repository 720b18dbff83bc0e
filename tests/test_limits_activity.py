"""What a result did with its limits (flexbvp.limits.activity): the values reached, the violation
and the active arcs, in summary.json, report.md and the figures (docs/outputs.md).

Two kinds of case. Synthetic trajectories whose active arcs are known in closed form (a sine
against a bound it crosses or touches, a parabola that dips inside a mesh interval, a flat arc
at a barrier-like standoff), on objects that have only what the measure reads. And problem 1's
unconstrained optimum judged against limits it was not solved with: its peak torque of joint 1
is 70.16 N m (the independent direct method's value, docs/solver.md), so a bound of 0.8 of
that peak is violated by 0.2 of it, and every output must say so.
"""

from __future__ import annotations

import json
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from flexbvp.config import dump_problem, parse_problem_text
from flexbvp.config.schema import Limits
from flexbvp.limits import activity as activity_module
from flexbvp.limits.activity import ACTIVE_RTOL, dense_grid, limit_activity, limits_summary
from flexbvp.plots import draw_figure
from flexbvp.report import write_output
from flexbvp.result_files import summary

T = 2.0  # s, the period of the synthetic sines and the end of their interval
OMEGA = 2 * np.pi / T


class Trajectory:
    """What limit_activity reads of a Solution: ``evaluate``, ``mesh``, ``problem``, ``arm``.

    ``signals`` maps a key of Solution.evaluate (``tau``, ``u``, ...) to a function of time
    returning its rows (shape (rows, m)); the other keys are zero."""

    ROWS = {"tau": 2, "theta": 2, "theta_dot": 2, "u": 1, "phi": 2}

    def __init__(self, signals, limits, mesh, *, redundant=(1,), flexible=(1,), rows=None):
        self.signals = signals
        self.mesh = np.asarray(mesh, dtype=float)
        self.t_final = float(self.mesh[-1])
        self.problem = SimpleNamespace(
            limits=limits, task=SimpleNamespace(redundant_joints=redundant)
        )
        deflection_rows = np.array([[1.0, 1.0]]) if rows is None else np.asarray(rows)
        self.arm = SimpleNamespace(
            flexible_links=flexible, tip_deflection_rows=lambda: deflection_rows
        )

    def evaluate(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = {key: np.zeros((rows, t.size)) for key, rows in self.ROWS.items()}
        for key, function in self.signals.items():
            out[key] = np.atleast_2d(function(t))
        return out


def sine_trajectory(amplitude: float, bound: float, nodes: int = 10) -> Trajectory:
    """``tau_1 = amplitude sin(2 pi t / T)`` against ``|tau_1| <= bound``, on ``nodes``
    uniform mesh nodes of [0, T] (10 nodes: T/4 falls inside a mesh interval)."""
    return Trajectory(
        {"tau": lambda t: np.vstack([amplitude * np.sin(OMEGA * t), 0 * t])},
        Limits(torque=(bound, None)),
        np.linspace(0.0, T, nodes),
    )


# --------------------------------------------------------------------- closed-form arcs


def test_a_sine_beyond_its_bound_is_active_between_the_arcsine_times():
    (entry,) = limit_activity(sine_trajectory(1.0, 0.8))
    tol = ACTIVE_RTOL * 0.8  # the bound's size is 0.8
    # active where sin(wt) >= 0.8 - tol: from t1 = arcsin(0.8 - tol) / w to T/2 - t1, and the
    # mirror image below -0.8 + tol half a period later
    t1 = np.arcsin(0.8 - tol) / OMEGA
    expected = [("upper", t1, T / 2 - t1), ("lower", T / 2 + t1, T - t1)]
    got = [(i.side, i.start, i.end) for i in entry.intervals]
    assert [side for side, _, _ in got] == ["upper", "lower"]
    assert_allclose([g[1:] for g in got], [e[1:] for e in expected], rtol=0, atol=1e-9)
    assert not any(i.touch for i in entry.intervals)  # crossed the bound: arcs
    # the deepest point of each arc is the sine's extreme, found between grid points
    assert_allclose([i.time for i in entry.intervals], [T / 4, 3 * T / 4], atol=1e-6)
    assert_allclose([entry.largest, entry.smallest], [1.0, -1.0], atol=1e-12)
    assert_allclose(entry.violation, 0.2, atol=1e-12)
    assert_allclose(entry.margin, -0.2 / 0.8, atol=1e-12)
    # at the mesh nodes alone the sine falls short of its peak (T/4 is not a node)
    nodes = np.linspace(0.0, T, 10)
    assert_allclose(entry.violation_at_nodes, np.max(np.sin(OMEGA * nodes)) - 0.8, atol=1e-14)
    assert entry.violation_at_nodes < entry.violation
    assert entry.violated


def test_a_sine_that_reaches_its_bound_touches_it_at_the_quarter_periods():
    (entry,) = limit_activity(sine_trajectory(0.8, 0.8))
    # within tol of 0.8 where sin(wt) >= 1 - ACTIVE_RTOL: a band around T/4 (and 3T/4)
    half = (T / 4) - np.arcsin(1 - ACTIVE_RTOL) / OMEGA
    assert [i.touch for i in entry.intervals] == [True, True]
    assert_allclose(
        [(i.start, i.end) for i in entry.intervals],
        [(T / 4 - half, T / 4 + half), (3 * T / 4 - half, 3 * T / 4 + half)],
        atol=1e-9,
    )
    assert_allclose([i.time for i in entry.intervals], [T / 4, 3 * T / 4], atol=1e-7)
    assert entry.violation <= 1e-15 and entry.margin == pytest.approx(0.0, abs=1e-15)
    assert not entry.violated or entry.violation <= 1e-15


def test_a_dip_inside_one_mesh_interval_is_found_and_located():
    # tau = 0.8 - c (t - t*)^2: at the grid points on either side of t* the margin is 5 tol,
    # so no grid point is within tol; the touch is at t*, within tol on t* +- sqrt(tol / c)
    mesh = np.linspace(0.0, T, 5)
    grid = dense_grid(mesh)
    h = grid[1] - grid[0]
    t_star = grid[20] + h / 2
    tol = ACTIVE_RTOL * 0.8
    c = 5 * tol / (h / 2) ** 2
    trajectory = Trajectory(
        {"tau": lambda t: np.vstack([0.8 - c * (t - t_star) ** 2, 0 * t])},
        Limits(torque=((None, 0.8), None)),
        mesh,
    )
    (entry,) = limit_activity(trajectory)
    assert np.all(0.8 - (0.8 - c * (grid - t_star) ** 2) > tol)  # the grid alone misses it
    (touch,) = entry.intervals
    assert touch.touch and touch.side == "upper"
    assert_allclose(touch.time, t_star, atol=1e-7)
    width = np.sqrt(tol / c)
    assert_allclose([touch.start, touch.end], [t_star - width, t_star + width], atol=1e-9)
    assert_allclose(entry.largest, 0.8, atol=1e-13)


def test_a_flat_arc_at_a_standoff_below_the_tolerance_is_an_arc():
    # a barrier solution's arc: 0.8 - delta on [a, b] (delta = tol / 8, never on the bound),
    # entered and left along parabolas 0.8 - delta - k (a - t)^2; within tol of 0.8 where
    # k (a - t)^2 <= tol - delta
    a, b, k = 0.6, 1.2, 1.0
    tol = ACTIVE_RTOL * 0.8
    delta = tol / 8

    def tau(t):
        outside = np.maximum(a - t, 0) ** 2 + np.maximum(t - b, 0) ** 2
        return np.vstack([0.8 - delta - k * outside, 0 * t])

    trajectory = Trajectory({"tau": tau}, Limits(torque=(0.8, None)), np.linspace(0, T, 41))
    (entry,) = limit_activity(trajectory)
    (arc,) = entry.intervals
    assert not arc.touch
    entry_width = np.sqrt((tol - delta) / k)
    assert_allclose([arc.start, arc.end], [a - entry_width, b + entry_width], atol=1e-9)
    assert_allclose(arc.margin, delta / 0.8, rtol=1e-9)  # the standoff, as a share of 0.8
    assert entry.violation == 0.0 and not entry.violated


def test_an_arc_left_linearly_has_its_junction_where_the_bound_is_reached():
    # a barrier solution's arc of a mixed constraint: the margin is the hyperbola
    # m (m - x) = delta^2 around the kink max(0, x), x = sigma (a - t) (the value leaves its
    # bound at the rate sigma at t = a). The tolerance rule puts the junction tol / sigma
    # early; extrapolated from the margins 2, 4 and 8 tol it lands on a to 9/8 delta^2 /
    # (tol sigma) (the hyperbola's offsets delta^2 / m at those margins)
    a, sigma, bound = 0.7, 1000.0, 80.0
    tol = ACTIVE_RTOL * bound
    delta = tol / 100

    def tau(t):
        x = sigma * (a - t)
        return np.vstack([-bound + (x + np.sqrt(x * x + 4 * delta**2)) / 2, 0 * t])

    limits = Limits(torque=((-bound, None), None))  # the lower end only: its size is 80
    (entry,) = limit_activity(Trajectory({"tau": tau}, limits, np.linspace(0, 1, 201)))
    (arc,) = entry.intervals
    assert not arc.touch and arc.side == "lower" and arc.end == 1.0
    # by the rule, where m = tol: x = tol - delta^2 / tol
    assert_allclose(arc.start, a - (tol - delta**2 / tol) / sigma, atol=1e-12)
    assert abs(arc.start_at_bound - a) <= 1.2 * delta**2 / (tol * sigma)
    assert abs(arc.start - a) > 300 * abs(arc.start_at_bound - a)
    assert arc.end_at_bound == 1.0  # the arc runs to the end of the horizon


def test_a_tangential_approach_has_its_junction_where_the_bound_is_reached():
    # the margin k (a - t)^2 before a, 0 after (a state constraint entered tangentially):
    # by the rule the junction is sqrt(tol / k) early, extrapolated it is a (p = 2 fitted)
    a, b, k = 0.6, 1.2, 1.0
    tol = ACTIVE_RTOL * 0.8

    def tau(t):
        outside = np.maximum(a - t, 0) ** 2 + np.maximum(t - b, 0) ** 2
        return np.vstack([0.8 - k * outside, 0 * t])

    trajectory = Trajectory({"tau": tau}, Limits(torque=(0.8, None)), np.linspace(0, T, 41))
    (entry,) = limit_activity(trajectory)
    (arc,) = entry.intervals
    assert_allclose([arc.start, arc.end], [a - np.sqrt(tol / k), b + np.sqrt(tol / k)], atol=1e-9)
    assert_allclose([arc.start_at_bound, arc.end_at_bound], [a, b], atol=1e-9)


def test_the_figures_shade_an_arc_between_its_junctions_at_the_bound():
    # the tangential approach above: the bound is reached at a and b (closed form), the
    # margin is the tolerance sqrt(tol / k) outside them; the shading is [a, b]
    from matplotlib.figure import Figure

    from flexbvp.plots.limits import draw_limits

    a, b, k = 0.6, 1.2, 1.0

    def tau(t):
        outside = np.maximum(a - t, 0) ** 2 + np.maximum(t - b, 0) ** 2
        return np.vstack([0.8 - k * outside, 0 * t])

    trajectory = Trajectory({"tau": tau}, Limits(torque=(0.8, None)), np.linspace(0, T, 41))
    entries = limit_activity(trajectory)
    ax = Figure().subplots()
    t = np.linspace(0, T, 401)
    ax.plot(t, tau(t)[0], label="tau_1")
    draw_limits(ax, entries, [0])
    (shade,) = [p for p in ax.patches if p.get_gid() == "active:torque:1:upper"]
    left, right = shade.get_x(), shade.get_x() + shade.get_width()
    assert_allclose([left, right], [a, b], atol=1e-9)
    labels = [text.get_text() for text in ax.get_legend().get_texts()]
    assert "active (junctions at the bound)" in labels


def test_a_touch_reaches_its_bound_at_its_time():
    (entry,) = limit_activity(sine_trajectory(0.8, 0.8))
    for touch in entry.intervals:
        assert touch.start_at_bound == touch.end_at_bound == touch.time


def test_an_item_far_inside_its_bound_is_never_active():
    (entry,) = limit_activity(sine_trajectory(0.5, 0.8))
    assert entry.intervals == ()
    assert entry.violation == 0.0
    # outside the active intervals the values are those of the dense grid (not refined)
    grid = dense_grid(np.linspace(0.0, T, 10))
    assert_allclose(entry.margin, (0.8 - np.max(0.5 * np.sin(OMEGA * grid))) / 0.8, atol=1e-14)


# --------------------------------------------------------------------- what is measured


def test_every_kind_reads_its_own_row():
    # each row of each quantity grows with its own slope, so the largest value names the row
    slopes = {"tau": [1, 2, 3], "theta_dot": [4, 5, 6], "theta": [7, 8, 9], "u": [10, 11],
              "phi": [1, 2, 3]}  # fmt: skip
    signals = {key: (lambda t, s=s: np.outer(s, t)) for key, s in slopes.items()}
    limits = Limits(
        torque=(None, (None, 100.0), None),
        joint_velocity=(None, None, 100.0),
        joint_angle=((-100.0, None), None, None),
        acceleration=(None, 100.0),
        tip_deflection=(None, 100.0),
    )
    # flexible links 1 and 3 (0-based 0 and 2); link 3's tip is 2 phi_3
    rows = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 2.0]])
    trajectory = Trajectory(
        signals, limits, np.linspace(0.0, T, 11), redundant=(1, 3), flexible=(0, 2), rows=rows
    )
    found = {(e.kind, e.item): e for e in limit_activity(trajectory)}
    expected = {
        ("torque", 2): ("tau_2", 2, 2 * T),
        ("joint_velocity", 3): ("theta_dot_3", 3, 6 * T),
        ("joint_angle", 1): ("theta_1", 1, 7 * T),
        ("acceleration", 2): ("u_2", 3, 11 * T),  # u_2 drives joint 3
        ("tip_deflection", 2): ("w_3(L_3)", 3, 2 * 3 * T),  # 2 phi_3, not phi_1 + phi_2
    }
    assert list(found) == list(expected)  # the problem file's order
    for key, (name, number, largest) in expected.items():
        entry = found[key]
        assert (entry.name, entry.number) == (name, number), key
        assert_allclose(entry.largest, largest, rtol=1e-14, err_msg=str(key))
        assert entry.smallest == 0.0


@pytest.mark.parametrize(
    ("bound", "size"),
    [(0.5, 0.5), ((None, 0.5), 0.5), ((-2.0, None), 2.0), ((0.2, 1.0), 0.4), ((0.0, None), 1.0)],
)
def test_the_bound_size_is_its_half_width_or_its_end(bound, size):
    trajectory = Trajectory(
        {"tau": lambda t: np.vstack([0.3 + 0 * t, 0 * t])},
        Limits(torque=(bound, None)),
        np.linspace(0.0, T, 3),
    )
    (entry,) = limit_activity(trajectory)
    assert entry.size == size
    assert entry.tolerance == ACTIVE_RTOL * size


def test_no_limits_measure_nothing():
    trajectory = Trajectory({}, Limits(), np.linspace(0.0, T, 3))
    assert limit_activity(trajectory) == []


def test_the_summary_carries_the_smoothing_record():
    trajectory = sine_trajectory(1.0, 0.8)
    record = {"parameter": "eps", "start": 1.0, "target": 1e-8, "reached": 1e-8, "steps": 9}
    trajectory.smoothing = record
    out = limits_summary(trajectory)
    assert out["smoothing"] == record
    assert out["active_relative_tolerance"] == ACTIVE_RTOL
    (item,) = out["items"]
    assert item["bound"] == [-0.8, 0.8] and item["joint"] == 1 and item["unit"] == "N m"
    assert [a["kind"] for a in item["active"]] == ["arc", "arc"]
    assert limits_summary(sine_trajectory(1.0, 0.8))["smoothing"] is None


# --------------------------------------------------------------------- a real solve

PEAK_TAU_1 = 70.16  # N m: problem 1's unconstrained optimum, by the independent direct method
BOUND_TAU_1 = 0.8 * PEAK_TAU_1
LIMITS = Limits(
    torque=(BOUND_TAU_1, None),
    joint_velocity=(None, 2.0),
    tip_deflection=(0.05,),  # the optimum's link 2 tip reaches 0.054 m (docs/verify.md)
)


@pytest.fixture(scope="module")
def judged():
    """Problem 1's unconstrained optimum, with limits it was not solved with."""
    from flexbvp import load_example, solve

    solution = solve(load_example("paper-deflection"))
    assert solution.success, solution.message
    solution.problem = replace(solution.problem, limits=LIMITS)
    return solution


@pytest.fixture(scope="module")
def folder(judged, tmp_path_factory):
    return write_output(judged, tmp_path_factory.mktemp("limits") / "p1")


def test_summary_json_reports_the_violated_torque_bound(folder):
    written = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    limits = written["limits"]
    assert limits["smoothing"] is None  # no smoothing: an unconstrained solve
    by_kind = {item["kind"]: item for item in limits["items"]}
    assert list(by_kind) == ["torque", "joint_velocity", "tip_deflection"]
    torque = by_kind["torque"]
    assert torque["bound"] == [-BOUND_TAU_1, BOUND_TAU_1]
    # the peak |tau_1| is 70.16 N m by the direct method (to its 4 digits)
    assert_allclose(max(torque["max"], -torque["min"]), PEAK_TAU_1, rtol=1e-4)
    assert_allclose(torque["violation"], PEAK_TAU_1 - BOUND_TAU_1, rtol=1e-3)
    assert torque["violation_at_nodes"] <= torque["violation"]
    assert torque["active"] and all(arc["kind"] == "arc" for arc in torque["active"])
    # the peak lies inside an arc beyond the bound
    deepest = min(torque["active"], key=lambda arc: arc["margin"])
    assert deepest["start"] < deepest["time"] < deepest["end"]
    assert_allclose(deepest["margin"], -torque["relative_violation"])
    deflection = by_kind["tip_deflection"]
    assert deflection["link"] == 2 and deflection["name"] == "w_2(L_2)"
    assert 0.05 < deflection["max"] < 0.06 and deflection["violation"] > 0


def test_the_arcs_agree_with_the_trajectory_they_describe(judged):
    # independent of the junction search: on a fine uniform grid, |tau_1| is within tol of the
    # bound exactly at the times inside the reported intervals
    (torque,) = [e for e in limit_activity(judged) if e.kind == "torque"]
    t = np.linspace(0.0, judged.t_final, 20001)
    tau = judged.evaluate(t)["tau"][0]
    active = np.abs(tau) >= BOUND_TAU_1 - torque.tolerance
    inside = np.zeros_like(active)
    for interval in torque.intervals:
        inside |= (t >= interval.start) & (t <= interval.end)
    assert np.array_equal(active, inside)


def test_report_md_says_the_plan_violates_its_limits(folder):
    text = (folder / "report.md").read_text(encoding="utf-8")
    section = text.split("## Limits", 1)[1].split("\n## ", 1)[0]
    assert "**The plan violates 3 of its 3 limit(s)**" in section
    assert "`tau_1`" in section and "`theta_dot_2`" in section and "`w_2(L_2)`" in section
    assert f"[-{BOUND_TAU_1:.4g}, {BOUND_TAU_1:.4g}] N m" in section
    # the torque's row lists its arcs as summary.json has them: in one column between the
    # junctions at the bound, in the next between the times where the margin is the tolerance
    written = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    torque = written["limits"]["items"][0]
    lines = [line for line in section.splitlines() if line.startswith("|")]
    header = [cell.strip() for cell in lines[0].strip("|").split("|")]
    row = next(line for line in lines if "`tau_1`" in line)
    cells = dict(zip(header, (cell.strip() for cell in row.strip("|").split("|")), strict=True))
    at_bound = cells["active: junctions at the bound"]
    within = cells["active: within tolerance"]
    for arc in torque["active"]:
        side = arc["side"]
        assert f"{arc['start_at_bound']:.6g}–{arc['end_at_bound']:.6g} s ({side})" in at_bound
        assert f"{arc['start']:.6g}–{arc['end']:.6g} s ({side})" in within
        # the two differ: the tolerance rule's ends lie outside the junctions at the bound
        assert arc["start"] < arc["start_at_bound"] and arc["end_at_bound"] < arc["end"]
    assert "*Junctions at the bound*" in section and "*Within tolerance*" in section


def test_report_md_says_when_the_smoothing_stopped_short(judged, tmp_path, monkeypatch):
    record = {"parameter": "eps", "start": 1.0, "target": 1e-8, "reached": 1e-4, "steps": 5}
    monkeypatch.setattr(judged, "smoothing", record, raising=False)
    write_output(judged, tmp_path / "out", plots=False)
    text = (tmp_path / "out" / "report.md").read_text(encoding="utf-8")
    assert "eps from 1 to 0.0001 in 5 step(s), target 1e-08" in text
    assert "not driven to its end" in text
    written = json.loads((tmp_path / "out" / "summary.json").read_text(encoding="utf-8"))
    assert written["limits"]["smoothing"] == record


def _tagged(figure) -> dict:
    """``{gid: artist}`` of every artist the limits drew."""
    found = {}
    for ax in figure.axes:
        for artist in [*ax.lines, *ax.patches]:
            gid = artist.get_gid()
            if gid and gid.split(":")[0] in ("limit", "active", "touch"):
                found[gid] = artist
    return found


def test_the_figures_draw_the_bounds_and_shade_the_arcs(judged, folder):
    for name in ("control_torques", "joints", "tip_deflection"):
        assert (folder / "figures" / f"{name}.png").is_file()
    torques = _tagged(draw_figure(judged, "control_torques"))
    for side, value in (("lower", -BOUND_TAU_1), ("upper", BOUND_TAU_1)):
        line = torques[f"limit:torque:1:{side}"]
        assert line.get_linestyle() == "--"
        assert_allclose(line.get_ydata(), [value, value])
    (torque,) = [e for e in limit_activity(judged) if e.kind == "torque"]
    shaded = sorted({gid for gid in torques if gid.startswith("active:torque:1:")})
    assert shaded == sorted({f"active:torque:1:{i.side}" for i in torque.intervals})
    joints = _tagged(draw_figure(judged, "joints"))
    assert_allclose(joints["limit:joint_velocity:2:upper"].get_ydata(), [2.0, 2.0])
    deflection = _tagged(draw_figure(judged, "tip_deflection"))
    assert_allclose(deflection["limit:tip_deflection:1:upper"].get_ydata(), [0.05, 0.05])
    # the bound is drawn in the colour of the curve it bounds (link 2's end, line 1)
    ax = draw_figure(judged, "tip_deflection").axes[0]
    bound = next(line for line in ax.lines if line.get_gid() == "limit:tip_deflection:1:upper")
    assert bound.get_color() == ax.lines[1].get_color()


def test_a_folder_with_limits_reloads_the_plan_it_holds(judged, folder):
    # the plan solves the problem without limits (no smoothing was recorded): reloaded, its
    # torques are the solve's, whatever the equations of the problem with limits would give
    from flexbvp.saved_solution import load_solution

    again = load_solution(folder)
    assert again.problem.limits == judged.problem.limits or not again.problem.limits.any
    t = np.linspace(0.0, judged.t_final, 501)
    assert_allclose(again.evaluate(t)["tau"], judged.evaluate(t)["tau"], rtol=0, atol=1e-6)
    assert getattr(again, "smoothing", None) is None


def test_flexbvp_plot_redraws_the_limits_from_the_folder(judged, folder):
    from flexbvp.saved_solution import load_solution

    if parse_problem_text(dump_problem(judged.problem)).limits != LIMITS:
        pytest.skip("this tree's problem-file parser does not read limits: back yet")
    again = load_solution(folder)
    assert again.problem.limits == LIMITS
    assert set(_tagged(draw_figure(again, "control_torques"))) == set(
        _tagged(draw_figure(judged, "control_torques"))
    )


# --------------------------------------------------------------------- without limits


def test_without_limits_nothing_of_the_limits_is_measured_or_written(
    paper_deflection, tmp_path, monkeypatch
):
    def refuse(solution):
        raise AssertionError("the limits were measured for a problem without limits")

    monkeypatch.setattr(activity_module, "_items", refuse)
    assert not paper_deflection.problem.limits.any
    assert "limits" not in summary(paper_deflection)
    out = write_output(paper_deflection, tmp_path / "plain")
    assert "## Limits" not in (out / "report.md").read_text(encoding="utf-8")
    assert "limits" not in json.loads((out / "summary.json").read_text(encoding="utf-8"))
    for name in ("control_torques", "joints", "tip_deflection"):
        assert _tagged(draw_figure(paper_deflection, name)) == {}


# --------------------------------------------------------------------- the documentation


def _documented_keys(table_heading: str) -> set[str]:
    """The keys in the first column of the table after ``table_heading`` in docs/outputs.md's
    "Limits" section."""
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "docs" / "outputs.md").read_text("utf-8")
    section = text.split("#### Limits", 1)[1].split("\n#### ", 1)[0]
    table = section.split(table_heading, 1)[1].split("\n\n", 2)[1]
    keys = set()
    for line in table.splitlines()[2:]:
        first = line.split("|")[1]
        keys.update(part.strip("` ") for part in first.replace(" or ", ",").split(","))
    return keys


def test_docs_outputs_lists_every_key_of_summary_limits():
    out = limits_summary(sine_trajectory(1.0, 0.8))
    assert _documented_keys('`summary.json["limits"]` holds') == set(out)
    item = out["items"][0]
    documented = _documented_keys("Each entry of `items`")
    assert documented - {"link"} == set(item)  # "joint or link": a tip deflection has link
    link = Trajectory({}, Limits(tip_deflection=(0.1,)), np.linspace(0.0, T, 3))
    assert documented - {"joint"} == set(limit_activity(link)[0].to_dict())


def test_a_trajectory_that_cannot_be_evaluated_is_not_reported_inside_its_bound():
    trajectory = Trajectory(
        {"tau": lambda t: np.vstack([np.where(t > 1.0, np.nan, 0.1), 0 * t])},
        Limits(torque=(0.8, None)),
        np.linspace(0.0, T, 5),
    )
    (entry,) = limit_activity(trajectory)
    assert np.isnan(entry.violation) and entry.violated

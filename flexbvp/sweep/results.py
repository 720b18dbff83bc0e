"""What a sweep writes beside its points: ``results.csv``, ``figures/`` and ``report.md``.

``results.csv`` has one row per finished point (docs/sweep.md, "Outputs"): the point's id, the
swept fields under their paths, ``success``, ``method``, ``cost.total``, every scalar of the
point's ``metrics`` under its name, ``solver.time_s``, how it started (``start``, ``neighbour``),
the point's whole time in its worker (``wall_time_s``) and the error that stopped it, if any. It
is rewritten after every point, atomically (a temporary file renamed over the old one), so a
reader never sees half a table and a crash loses nothing that was finished.
"""

from __future__ import annotations

import csv
import io
import math
import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["RESULTS_FILE", "point_row", "write_csv_atomically", "write_figures", "write_report"]

RESULTS_FILE = "results.csv"
#: Columns after the swept fields, before the metrics.
_HEAD = ("success", "method", "cost.total")
#: Columns after the metrics.
_TAIL = ("solver.time_s", "start", "neighbour", "wall_time_s", "error")


def point_row(values: dict, summary: dict | None, record: dict, error: str = "") -> dict:
    """The ``results.csv`` row of a point (``summary`` None: it stopped with ``error``)."""
    row: dict = {"point": record["id"], **values}
    if summary is None:
        row.update({"success": False, "error": error})
    else:
        row.update(
            {
                "success": bool(summary["success"]),
                "method": summary["method"],
                "cost.total": summary["cost"]["total"],
            }
        )
        for name, value in summary["metrics"].items():
            if value is None or isinstance(value, int | float) and not isinstance(value, bool):
                row[name] = value
        row["solver.time_s"] = summary["solver"]["time_s"]
    row["start"] = record.get("start", "")
    row["neighbour"] = record.get("neighbour") or ""
    if "wall_time_s" in record:
        row["wall_time_s"] = record["wall_time_s"]
    return row


def columns(paths, rows) -> list[str]:
    """The header: point, the swept fields, the fixed head, every metric seen, the tail."""
    metrics: dict[str, None] = {}
    fixed = {"point", *paths, *_HEAD, *_TAIL}
    for row in rows:
        metrics.update({key: None for key in row if key not in fixed})
    return ["point", *paths, *_HEAD, *metrics, *_TAIL]


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "" if not math.isfinite(value) else f"{value:.12g}"
    return str(value)


def write_csv_atomically(path: Path, paths, rows: list[dict]) -> None:
    """``results.csv`` from ``rows`` (in point order), by a temporary file and os.replace."""
    header = columns(paths, rows)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow([_cell(row.get(name)) for name in header])
    path = Path(path)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(handle, "w", encoding="utf-8", newline="") as stream:
            stream.write(buffer.getvalue())
            stream.flush()
            os.fsync(stream.fileno())
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(temporary, 0o666 & ~mask)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def metric_names(rows: list[dict], paths) -> list[str]:
    """The numeric columns worth a figure: ``cost.total`` and every metric."""
    header = columns(paths, rows)
    fixed = {"point", *paths, "success", "method", *_TAIL}
    return [name for name in header if name not in fixed]


def write_figures(folder: Path, sweep, rows: list[dict]) -> list[str]:
    """One figure per metric against the swept fields: a line per field, or a heat map when a
    grid has two fields; failed points are left out (a gap in the line, a blank cell).
    Returns the file names written."""
    from ..plots.panels import DPI, SIZE, new_figure, plain, save

    folder = Path(folder)
    folder.mkdir(exist_ok=True)
    by_id = {row["point"]: row for row in rows}
    written = []
    for metric in metric_names(rows, sweep.paths):
        values = np.full(len(sweep.points), np.nan)
        for k, point in enumerate(sweep.points):
            row = by_id.get(point.id)
            if row is not None and row.get("success") and row.get(metric) is not None:
                values[k] = float(row[metric])
        if sweep.mode == "grid" and len(sweep.shape) == 2:
            figure, axes = new_figure(nrows=1, ncols=1)
            ax = axes.flat[0]
            grid = values.reshape(sweep.shape)
            mesh = ax.pcolormesh(_edges(sweep.axes[1]), _edges(sweep.axes[0]), grid, shading="flat")
            figure.colorbar(mesh, ax=ax, label=metric)
            ax.set_xlabel(plain(sweep.paths[1]))
            ax.set_ylabel(plain(sweep.paths[0]))
        else:
            size = (SIZE[0], max(SIZE[1], 2.6 * len(sweep.paths)))
            figure, axes = new_figure(size, nrows=len(sweep.paths), ncols=1, sharex=False)
            for ax, path in zip(axes.flat, sweep.paths, strict=True):
                x = np.array([point.values[path] for point in sweep.points])
                if sweep.mode == "grid" and len(sweep.paths) == 1:
                    ax.plot(x, values, "o-", ms=3)
                else:
                    ax.plot(x, values, "o", ms=3)
                ax.set_xlabel(plain(path))
                ax.set_ylabel(plain(metric))
                ax.grid(True, alpha=0.3)
        figure.suptitle(plain(f"{sweep.name}: {metric}"))
        name = f"{metric}.png"
        save(figure, folder / name, DPI)
        written.append(name)
    return written


def _edges(centres) -> np.ndarray:
    """Cell edges around the values of an axis (midpoints; half a step beyond the ends)."""
    c = np.asarray(centres, dtype=float)
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    middle = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[c[0] - (middle[0] - c[0])], middle, [c[-1] + (c[-1] - middle[-1])]])


def write_report(folder: Path, sweep, rows: list[dict], figures: list[str]) -> None:
    """``report.md``: the sweep, how its points went and started, the table and the figures."""
    done = [row for row in rows if row.get("error", "") == ""]
    converged = [row for row in done if row.get("success")]
    errors = [row for row in rows if row.get("error")]
    lines = [
        f"# Sweep {sweep.name}",
        "",
        f"- base problem: {sweep.base_source} ({sweep.base.name})",
        f"- mode: {sweep.mode}; fields: {', '.join(sweep.paths)}; {len(sweep.points)} points",
        f"- finished: {len(rows)}; converged: {len(converged)}; did not converge: "
        f"{len(done) - len(converged)}; stopped by an error: {len(errors)}",
    ]
    starts: dict[str, list[float]] = {}
    for row in done:
        kind = "neighbour" if row.get("start") == "neighbour" else "cold"
        if row.get("start", "").startswith("cold (neighbour"):
            kind = "cold after a failed neighbour start"
        starts.setdefault(kind, []).append(row.get("wall_time_s"))
    for kind, times in starts.items():
        known = [float(t) for t in times if t is not None]
        median = f", median time per point {np.median(known):.3g} s" if known else ""
        lines.append(f"- {kind} starts: {len(times)}{median}")
    lines += ["", "## Points", ""]
    shown = [*sweep.paths, "success", "cost.total", *metric_names(rows, sweep.paths)[1:], "start"]
    lines.append("| point | " + " | ".join(shown) + " |")
    lines.append("|" + "---|" * (len(shown) + 1))
    for row in rows:
        cells = [_cell(row.get(name)) if name != "success" else _yes(row) for name in shown]
        lines.append(f"| {row['point']} | " + " | ".join(cells) + " |")
    if errors:
        lines += ["", "## Errors", ""]
        lines += [f"- point {row['point']}: {row['error']}" for row in errors]
    if figures:
        lines += ["", "## Figures", ""]
        lines += [f"![{name}](figures/{name})" for name in figures]
    text = "\n".join(lines) + "\n"
    (Path(folder) / "report.md").write_text(text, encoding="utf-8")


def _yes(row: dict) -> str:
    if row.get("error"):
        return "error"
    return "yes" if row.get("success") else "no"

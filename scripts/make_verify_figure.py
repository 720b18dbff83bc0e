"""The README's figure of plans replayed by ``flexbvp verify``: planned against replayed tip
deflection, one panel per output folder.

Usage::

    python scripts/make_verify_figure.py OUT1 OUT2 ... [--out docs/figures/verify-problem-1.png]

Each ``OUT`` is an output folder of ``flexbvp solve`` on which ``flexbvp verify`` has run
(``OUT/trajectory.csv`` and ``OUT/verify/replay.csv``, docs/verify.md); its panel is titled with
the problem's name.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from flexbvp.plots.panels import Curve, draw_panel, new_figure, save
from flexbvp.rundata import load_run

DEFAULT_OUT = Path(__file__).resolve().parent.parent / "docs" / "figures" / "verify-problem-1.png"
DPI = 100


def _replay(folder: Path) -> dict[str, np.ndarray]:
    with open(folder / "verify" / "replay.csv", newline="", encoding="utf-8") as stream:
        rows = list(csv.reader(stream))
    values = np.array(rows[1:], dtype=float)
    return {name: values[:, k] for k, name in enumerate(rows[0])}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    figure, axes = new_figure(size=(5.6, 1.9 * len(args.folders)), nrows=len(args.folders))
    for k, (ax, folder) in enumerate(zip(axes[:, 0], args.folders, strict=True)):
        run = load_run(folder)
        replay = _replay(folder)
        during = replay["t"] <= run.t[-1]
        result = json.loads((folder / "verify" / "verify.json").read_text(encoding="utf-8"))
        draw_panel(
            ax,
            [
                Curve(run.t, run.columns["tip_deflection"], "plan"),
                Curve(replay["t"][during], replay["tip_deflection"][during], "replay", "--"),
            ],
            ylabel="tip defl. (m)",
            xlabel="t (s)" if k == len(args.folders) - 1 else None,
            title=f"{run.name}: peak {result['planned_max_tip_deflection']:.3g} m planned, "
            f"{result['replayed_max_tip_deflection']:.3g} m replayed",
            fontsize=8,
        )
    save(figure, args.out, DPI)
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

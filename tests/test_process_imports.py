"""What a command loads: ``flexbvp check`` runs every check of a solve without a solver.

A check reads the file, builds the arm from its generated code (cached) and projects the start:
NumPy only. SciPy's integrators, optimisers and sparse solvers, matplotlib and SymPy are the
solve's, the figures' and a cold cache's (docs/problem-file.md, "What flexbvp check checks").
``import flexbvp`` and ``flexbvp --version`` load not even NumPy. A solve by collocation loads
no multiple shooting (imported where shooting is asked for).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import flexbvp
from flexbvp.examples import example_text, load_example

ROOT = Path(__file__).resolve().parent.parent
NOT_FOR_A_CHECK = (
    "scipy.integrate",
    "scipy.optimize",
    "scipy.sparse",
    "matplotlib",
    "sympy",
    # the cache key reads SymPy's version from its release.py, not from the distribution's
    # metadata (importlib.metadata and the email parser behind it: some 30 ms)
    "importlib.metadata",
    # a problem file's check asks only whether the document is a sweep: not the sweep's
    # workers, their process pool and the result files (flexbvp.sweep loads them on use)
    "flexbvp.sweep.run",
    "concurrent.futures",
    "multiprocessing",
)


#: what ``import flexbvp`` and ``flexbvp --version`` need none of
NOT_FOR_THE_VERSION = ("numpy", "yaml", *NOT_FOR_A_CHECK)
#: what a solve of problem 1 by collocation (the default) needs none of: multiple shooting,
#: the figures' modules with --no-plots
NOT_FOR_PROBLEM_1 = ("flexbvp.solvers.shooting", "flexbvp.plots", "PIL")


def _loaded_by(
    arguments: list[str] | None, watched: tuple[str, ...] = NOT_FOR_A_CHECK
) -> tuple[subprocess.CompletedProcess, list[str]]:
    """Run ``flexbvp ARGUMENTS`` (``None``: only ``import flexbvp``) in a fresh interpreter;
    the modules of ``watched`` it loaded (beyond those the interpreter's own start-up, its
    ``site``, had loaded)."""
    # --version ends the process from inside main (argparse): the modules are listed at exit
    run = "code = 0\n" if arguments is None else f"code = main({arguments!r})\n"
    script = (
        "import atexit, sys\n"
        "before = set(sys.modules)\n"
        "atexit.register(lambda: print(sorted((set(WATCHED) & set(sys.modules)) - before)))\n"
        f"WATCHED = {watched!r}\n"
        + ("import flexbvp\n" if arguments is None else "from flexbvp.cli import main\n")
        + run
        + "sys.exit(code)\n"
    )
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    done = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        env=dict(os.environ, PYTHONPATH=path, MPLBACKEND="Agg"),
        timeout=120,
        check=False,
    )
    return done, done.stdout.splitlines()[-1:]


def test_check_loads_no_solver_no_plotting_and_no_sympy(tmp_path):
    flexbvp.preflight(load_example("paper-deflection"))  # the generated code in the cache
    path = tmp_path / "p1.yaml"
    path.write_text(example_text("paper-deflection"), encoding="utf-8")
    done, loaded = _loaded_by(["check", str(path)])
    assert done.returncode == 0, done.stderr
    assert "valid (paper-deflection" in done.stdout
    assert loaded == ["[]"], loaded


def test_check_still_refuses_what_solve_refuses_without_a_solver(tmp_path):
    # the schedule check moved with preflight: a listed continuation that rises is refused
    text = example_text("paper-deflection") + "solver:\n  continuation: [1, 10]\n"
    path = tmp_path / "rising.yaml"
    path.write_text(text, encoding="utf-8")
    done, loaded = _loaded_by(["check", str(path)])
    assert done.returncode == 2, done.stdout + done.stderr
    assert "solver.continuation" in done.stderr
    assert "Traceback" not in done.stderr
    assert loaded == ["[]"], loaded


def test_solve_without_figures_loads_no_plotting_and_no_sympy(tmp_path):
    # --no-plots: matplotlib (some 0.4 s of import) is the figures' alone, SymPy a cold cache's
    # (the first run derives the problem's generated code; the second finds it in the cache)
    path = tmp_path / "p1.yaml"
    path.write_text(example_text("paper-deflection"), encoding="utf-8")
    watched = (*NOT_FOR_A_CHECK, *NOT_FOR_PROBLEM_1)
    for run in ("first", "second"):
        out = tmp_path / run
        arguments = ["solve", str(path), "-o", str(out), "--quiet", "--no-plots"]
        done, loaded = _loaded_by(arguments, watched)
        assert done.returncode == 0, done.stderr
    assert (out / "summary.json").is_file() and not (out / "figures").exists()
    assert "matplotlib" not in loaded[0] and "sympy" not in loaded[0], loaded
    assert not [name for name in NOT_FOR_PROBLEM_1 if repr(name) in loaded[0]], loaded


def test_import_and_version_load_nothing_numerical():
    done, loaded = _loaded_by(None, NOT_FOR_THE_VERSION)
    assert done.returncode == 0, done.stderr
    assert loaded == ["[]"], loaded
    done, loaded = _loaded_by(["--version"], NOT_FOR_THE_VERSION)
    assert done.returncode == 0, done.stderr
    assert flexbvp.__version__ in done.stdout
    assert loaded == ["[]"], loaded

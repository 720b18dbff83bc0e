"""The code base's shape: no import cycles (scripts/check_import_cycles.py), a documented API."""

from __future__ import annotations

import ast
import importlib.util
import sys
from pathlib import Path

import flexbvp

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location(
    "check_import_cycles", ROOT / "scripts" / "check_import_cycles.py"
)
checker = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = checker
spec.loader.exec_module(checker)


def test_no_module_of_the_package_is_in_an_import_cycle(capsys):
    assert checker.main(["check", str(ROOT / "flexbvp")]) == 0, capsys.readouterr().out


def test_the_checker_finds_a_lazy_cycle(tmp_path, capsys):
    package = tmp_path / "pkg"
    (package / "sub").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "sub" / "__init__.py").write_text("")
    (package / "a.py").write_text("from .sub import b\n")
    # a lazy import inside a function closes the cycle
    (package / "sub" / "b.py").write_text("def f():\n    from .. import a\n")
    (package / "c.py").write_text("import pkg.a\n")
    assert checker.main(["check", str(package)]) == 1
    assert capsys.readouterr().out == "import cycle: pkg.a <-> pkg.sub.b\n"


def test_the_public_api_is_what_all_lists():
    for name in flexbvp.__all__:
        assert hasattr(flexbvp, name), name
    public = {name for name in vars(flexbvp) if not name.startswith("_")}
    submodules = {name for name in public if type(getattr(flexbvp, name)).__name__ == "module"}
    assert public - submodules == set(flexbvp.__all__) - {"__version__"}


def test_the_checker_counts_the_package_init_an_import_runs(tmp_path, capsys):
    # top imports pkg.sub.worker, which runs pkg/sub/__init__ first; that imports helper, which
    # imports top: a cycle at run time although no module names another that names it back
    package = tmp_path / "pkg"
    (package / "sub").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "top.py").write_text("from .sub.worker import work\n")
    (package / "sub" / "__init__.py").write_text("from .helper import helps\n")
    (package / "sub" / "worker.py").write_text("def work():\n    pass\n")
    (package / "sub" / "helper.py").write_text("from ..top import work\n")
    assert checker.main(["check", str(package)]) == 1
    assert capsys.readouterr().out == "import cycle: pkg.sub <-> pkg.sub.helper <-> pkg.top\n"


# ----------------------------------------------------------------------------- the layers


def _imports(path: Path, *, lazy_only: bool = False) -> set[str]:
    """The modules ``path`` imports (dotted, absolute), at any depth or (``lazy_only``) inside a
    function only."""
    package = ".".join(path.relative_to(ROOT).with_suffix("").parts)
    tree = ast.parse(path.read_text(encoding="utf-8"))
    nodes = ast.walk(tree)
    if lazy_only:
        functions = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)]
        nodes = (inner for function in functions for inner in ast.walk(function))
    found = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")
            if path.name != "__init__.py":
                base = base[:-1]
            if node.level:
                base = base[: len(base) - (node.level - 1)]
                origin = ".".join(base + ([node.module] if node.module else []))
            else:
                origin = node.module or ""
            found.add(origin)
            found.update(f"{origin}.{alias.name}" for alias in node.names)
    return found


def _modules(folder: str) -> list[Path]:
    return sorted((ROOT / "flexbvp" / folder).rglob("*.py"))


def test_the_layers_import_only_downwards():
    """events <- solvers <- planner (and options) <- search <- the edges: a lower layer never
    imports a higher one, lazily or not."""
    events = _imports(ROOT / "flexbvp" / "events.py")
    assert not {name for name in events if name.startswith("flexbvp")}, events
    for path in _modules("solvers"):
        outside = {
            name
            for name in _imports(path)
            if name.startswith("flexbvp.")
            and not name.startswith(("flexbvp.solvers", "flexbvp.events", "flexbvp.exceptions"))
        }
        assert not outside, (path, outside)
        assert not {name for name in _imports(path) if name.startswith("sympy")}, path
    below_search = [ROOT / "flexbvp" / name for name in ("planner.py", "options.py")]
    for folder in ("solvers", "model", "ocp", "codegen", "config", "direct"):
        below_search += _modules(folder)
    for path in below_search:
        upward = {name for name in _imports(path) if name.startswith("flexbvp.search")}
        assert not upward, (path, upward)


def test_the_search_hides_no_dependency_in_a_lazy_import():
    for path in _modules("search") + [ROOT / "flexbvp" / "planner.py"]:
        lazy = {name for name in _imports(path, lazy_only=True) if name.startswith("flexbvp")}
        assert not lazy, (path, lazy)


# ----------------------------------------------------------------------------- sizes

MAX_FUNCTION_LINES = 80
MAX_PARAMETERS = 8
MAX_MODULE_LINES = 600
#: ``(module, function)``: a longer function or one with more parameters, and why (lines are
#: counted without the docstring).
EXCEPTIONS = {
    # the public solve's keywords are its documented interface (problem, options, method, progress,
    # events, planning, guess, guess_R_scale): one function a user calls
    ("flexbvp/search/solve.py", "solve"),
    # solve_by_homotopy's keywords are its public interface; homotopy_solve mirrors them
    ("flexbvp/search/homotopy.py", "solve_by_homotopy"),
    ("flexbvp/search/homotopy.py", "homotopy_solve"),
    # scipy.integrate.solve_bvp's signature, kept so that a SciPy user's call runs unchanged
    ("flexbvp/solvers/api.py", "solve_bvp"),
    # the method contract: solve_bvp's options, the same for every method
    ("flexbvp/solvers/api.py", "solve_problem"),
    ("flexbvp/solvers/api.py", "_shooting_after"),
    ("flexbvp/solvers/collocation.py", "solve"),
    ("flexbvp/solvers/lobatto.py", "solve"),
    ("flexbvp/solvers/shooting/__init__.py", "solve"),
    ("flexbvp/solvers/shooting/setup.py", "from_inputs"),
    ("flexbvp/solvers/initial_guess.py", "forward_guess"),
}


def _code_lines(node) -> int:
    """A function's lines without its docstring (the documentation is not what makes it long)."""
    lines = node.end_lineno - node.lineno + 1
    first = node.body[0]
    if isinstance(first, ast.Expr) and isinstance(getattr(first, "value", None), ast.Constant):
        if isinstance(first.value.value, str):
            lines -= first.end_lineno - first.lineno + 1
    return lines


def _sizes():
    for folder in ("search", "solvers"):
        for path in _modules(folder):
            text = path.read_text(encoding="utf-8")
            relative = str(path.relative_to(ROOT))
            yield relative, None, len(text.splitlines()), 0
            for node in ast.walk(ast.parse(text)):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    args = node.args
                    count = len(args.posonlyargs + args.args + args.kwonlyargs)
                    count += bool(args.vararg) + bool(args.kwarg)
                    if args.args and args.args[0].arg in ("self", "cls"):
                        count -= 1
                    yield relative, node.name, _code_lines(node), count


def test_no_function_or_module_of_the_search_and_solvers_is_too_long():
    too_long = []
    for module, function, lines, parameters in _sizes():
        if function is None:
            if lines > MAX_MODULE_LINES:
                too_long.append(f"{module}: {lines} lines")
            continue
        if (module, function) in EXCEPTIONS:
            continue
        if lines > MAX_FUNCTION_LINES or parameters > MAX_PARAMETERS:
            too_long.append(f"{module}:{function}: {lines} lines, {parameters} parameters")
    assert not too_long, "\n".join(too_long)


def test_the_size_rule_sees_a_long_function(tmp_path):
    # the measure itself: a 90-line function with nine parameters is counted as such
    body = "".join(f"    x{i} = {i}\n" for i in range(88))
    source = f"def f(a, b, c, d, e, f, g, h, i):\n    '''doc'''\n{body}"
    node = ast.parse(source).body[0]
    assert _code_lines(node) == 89  # the docstring's line not counted
    assert len(node.args.args) == 9

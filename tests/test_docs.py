"""The README and docs/ say what the code does: their command lines parse, their option lists are
the parser's, their library example prints what its comments say, and the sample last line of
``flexbvp solve`` is the one the command prints.

Oracle: the argument parser of ``flexbvp`` itself (``flexbvp.cli.build_parser``) and the output
of the commands and library calls the pages show.
"""

from __future__ import annotations

import contextlib
import io
import re
import shlex
from pathlib import Path

import pytest

from flexbvp.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def _fenced_blocks(page: Path) -> list[tuple[str, str]]:
    """``(language, text)`` of every fenced code block of ``page``."""
    blocks, language, lines, inside = [], "", [], False
    for line in page.read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            if inside:
                blocks.append((language, "\n".join(lines)))
                lines = []
            else:
                language = line[3:].strip()
            inside = not inside
        elif inside:
            lines.append(line)
    return blocks


def _command_lines() -> list[tuple[str, str]]:
    """``(page, command)`` for every ``flexbvp ...`` command of the pages' shell blocks: one
    per ``&&``-separated part, comments and redirections removed. Synopses (with ``[...]``
    placeholders) are the command table's, tested below."""
    found = []
    for page in PAGES:
        for language, text in _fenced_blocks(page):
            if language not in ("", "console", "sh", "bash", "shell"):
                continue
            for line in text.splitlines():
                line = line.split(" #", 1)[0].strip()
                for part in line.split("&&"):
                    part = part.strip()
                    if not part.startswith("flexbvp ") and part != "flexbvp":
                        continue
                    if "[" in part or "|" in part:
                        continue
                    part = re.sub(r"<\([^)]*\)", "problem.yaml", part)
                    part = re.sub(r"\s*>\s*\S+", "", part)
                    found.append((page.name, part))
    return found


@pytest.mark.parametrize(("page", "command"), _command_lines())
def test_every_command_line_of_the_docs_is_accepted_by_the_parser(page, command):
    argv = shlex.split(command)[1:]
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            build_parser().parse_args(argv)
        except SystemExit:  # a usage error
            pytest.fail(f"{page}: `{command}` is refused by the parser: {err.getvalue()}")


def _subcommands() -> dict:
    parser = build_parser()
    for action in parser._actions:
        if action.__class__.__name__ == "_SubParsersAction":
            return dict(action.choices)
    raise AssertionError("flexbvp has no subcommands")


OPTION = r"(?<![\w-])--?[a-zA-Z][\w-]*"


def _options(subparser) -> list[tuple[str, ...]]:
    """The option strings of each option of ``subparser`` but help (``("-o", "--output")``)."""
    return [
        tuple(action.option_strings)
        for action in subparser._actions
        if action.option_strings and "--help" not in action.option_strings
    ]


def _synopses() -> list[tuple[str, str, str]]:
    """``(page, command, synopsis)`` of every row of a command table (``| `flexbvp CMD ...` |``)."""
    rows = []
    for page in PAGES:
        for line in page.read_text(encoding="utf-8").splitlines():
            match = re.match(r"\| `flexbvp ([a-z]+)( [^`]*)?` \|", line)
            if match:
                rows.append((page.name, match.group(1), match.group(0)))
    return rows


@pytest.mark.parametrize(("page", "command", "synopsis"), _synopses())
def test_the_command_tables_list_exactly_the_options_of_each_command(page, command, synopsis):
    commands = _subcommands()
    assert command in commands, f"{page}: no command `flexbvp {command}`"
    named = set(re.findall(OPTION, synopsis.split("`")[1]))
    options = _options(commands[command])
    known = {name for strings in options for name in strings}
    assert named <= known, f"{page}: `flexbvp {command}` has no option {sorted(named - known)}"
    missing = [strings[-1] for strings in options if not named & set(strings)]
    assert not missing, f"{page}: the row of `flexbvp {command}` does not name {missing}"


def test_the_readme_has_a_row_for_every_command():
    listed = {command for page, command, _ in _synopses() if page == "README.md"}
    assert set(_subcommands()) <= listed


def _matches_comment(printed: str, comment: str) -> bool:
    """Whether ``printed`` starts with what ``comment`` says: words equal, numbers equal to the
    digits the comment shows."""
    said = comment.replace(":", " ").split()
    got = printed.split()
    if len(got) < 1:
        return False
    for expected, actual in zip(said, got, strict=False):
        if re.fullmatch(NUMBER, expected) and re.fullmatch(NUMBER, actual):
            digits = len(expected.split(".")[1]) if "." in expected else 0
            if round(float(actual), digits) != float(expected):
                return False
        elif expected != actual:
            return False
    return True


@pytest.mark.slow  # solves problem 2
def test_the_readme_library_example_prints_what_its_comments_say(tmp_path, monkeypatch):
    (language, code), *_ = [b for b in _fenced_blocks(ROOT / "README.md") if b[0] == "python"]
    expected = [
        line.split("#", 1)[1].strip()
        for line in code.splitlines()
        if line.startswith("print(") and "#" in line
    ]
    monkeypatch.chdir(tmp_path)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code.replace("progress=print", "progress=None"), "README", "exec"), {})
    printed = out.getvalue().splitlines()
    assert len(printed) == len(expected)
    for line, comment in zip(printed, expected, strict=True):
        assert _matches_comment(line, comment), f"printed {line!r}, the README says {comment!r}"


@pytest.mark.slow  # solves problem 1
def test_the_sample_last_line_of_solve_is_the_one_it_prints(tmp_path):
    from cli_helpers import run

    sample = next(
        line
        for line in (ROOT / "docs" / "outputs.md").read_text(encoding="utf-8").splitlines()
        if line.startswith("paper-deflection: converged")
    )
    code, _, err = run(["solve", "-o", str(tmp_path / "p1"), "--no-plots"])
    assert code == 0
    last = [line for line in err.splitlines() if line.startswith("paper-deflection:")][-1]
    # the same words, any numbers
    shape = NUMBER.join(re.escape(piece) for piece in re.split(NUMBER, sample.split(" -> ")[0]))
    assert re.fullmatch(shape, last.split(" -> ")[0]), (
        f"docs/outputs.md shows\n  {sample}\nflexbvp solve prints\n  {last}"
    )

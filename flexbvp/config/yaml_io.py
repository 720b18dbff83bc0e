"""Problem files as YAML: safe, bounded reading, and writing back with every default filled in.

Reading uses PyYAML's safe loader (no tags that build Python objects) with three additions:
duplicate keys are an error (PyYAML silently keeps the last one); an integer written with more
than :data:`MAX_INTEGER_CHARACTERS` characters is kept as an
:class:`~flexbvp.config.reader.OversizedInteger` that validation reports as too large for
the field it sits in; and a file or text larger than :data:`MAX_FILE_BYTES` is refused before
any of it is parsed (docs/problem-file.md, "Value ranges").
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml

from ..exceptions import ConfigError
from .reader import OversizedInteger
from .schema import Problem
from .validation import parse_problem

__all__ = [
    "MAX_FILE_BYTES",
    "MAX_INTEGER_CHARACTERS",
    "dump_problem",
    "load_problem",
    "parse_problem_text",
    "parse_yaml_text",
    "read_text_file",
]

#: Largest problem file (bytes) or text (characters) accepted. A problem file is a few
#: kilobytes (a ten-link arm with a full custom Q matrix stays well under 100 KiB); the cap
#: keeps a wrong file (a log, a data dump, /dev/zero) from being read into memory and parsed.
MAX_FILE_BYTES = 256 * 1024
#: Longest integer literal converted; no float has more than 309 digits, and converting very
#: long literals takes time quadratic in their length (Python refuses beyond 4300 digits).
MAX_INTEGER_CHARACTERS = 1000


class _StrictLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses duplicate keys and does not convert huge integers."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue  # ``<<:`` merges may be overridden on purpose
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                except TypeError:  # unhashable: the base class reports it properly
                    continue
                if duplicate:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {key!r}", key_node.start_mark
                    )
                seen.add(key)
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_int(self, node):
        text = self.construct_scalar(node)
        if len(text) > MAX_INTEGER_CHARACTERS:
            return OversizedInteger(text)
        return super().construct_yaml_int(node)


_StrictLoader.add_constructor("tag:yaml.org,2002:int", _StrictLoader.construct_yaml_int)


def _too_large(source: str, what: str, size: int | None) -> ConfigError:
    """``what`` (the file, the text) has ``size`` bytes or characters (None: unknown)."""
    unit = "characters" if what == "the text" else "bytes"
    has = f"has {size} {unit}, more than" if size is not None else "has more than"
    limit = f"{MAX_FILE_BYTES // 1024} KiB"
    return ConfigError([f"{source}: {what} {has} the {limit} a problem file may have"], source)


def parse_problem_text(text: str, source: str = "<text>") -> Problem:
    """Read and validate a problem given as YAML text.

    Parameters
    ----------
    text : str
        The content of a problem file (docs/problem-file.md).
    source : str, optional
        Where it came from, used in messages and kept on the error (``error.source``).

    Returns
    -------
    Problem

    Raises
    ------
    ConfigError
        If the text is longer than :data:`MAX_FILE_BYTES` characters, is not valid YAML (the
        message has the line and column), or describes an invalid problem (every problem, one
        per line).
    """
    return parse_problem(parse_yaml_text(text, source), source)


def parse_yaml_text(text: str, source: str = "<text>"):
    """The document of a YAML text, read as problem files are (safe, bounded, no duplicate keys).

    Raises ConfigError (one line, with the line and column where known) if the text is longer
    than :data:`MAX_FILE_BYTES` characters or is not valid YAML.
    """
    if len(text) > MAX_FILE_BYTES:
        raise _too_large(source, "the text", len(text))
    try:
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 -- a SafeLoader
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        where = f"{source}:{mark.line + 1}:{mark.column + 1}" if mark else source
        raise ConfigError([f"{where}: invalid YAML: {error.problem or error}"], source) from None
    except yaml.YAMLError as error:
        raise ConfigError([f"{source}: invalid YAML: {error}"], source) from None
    except RecursionError:
        raise ConfigError([f"{source}: invalid YAML: nested too deeply"], source) from None


def _read_bounded(path: str | Path, source: str) -> bytes:
    """The file's bytes; its size is checked before it is read, and reading stops at the cap."""
    with open(path, "rb") as handle:
        size = os.fstat(handle.fileno()).st_size
        if size > MAX_FILE_BYTES:
            raise _too_large(source, "the file", size)
        # Devices and pipes report no size (or a wrong one): never read past the cap.
        data = handle.read(MAX_FILE_BYTES + 1)
    if len(data) > MAX_FILE_BYTES:
        raise _too_large(source, "the file", None)
    return data


def load_problem(path: str | Path) -> Problem:
    """Read and validate a problem file.

    Parameters
    ----------
    path : str or pathlib.Path
        A YAML file in the format of docs/problem-file.md, of at most :data:`MAX_FILE_BYTES`
        bytes.

    Returns
    -------
    Problem

    Raises
    ------
    ConfigError
        If the file cannot be read, is larger than :data:`MAX_FILE_BYTES` (checked before it
        is read), is not UTF-8 text, is not valid YAML (the message has the line and column),
        or describes an invalid problem (every problem, one per line).
    """
    source = str(path)
    return parse_problem_text(read_text_file(path, "a problem file"), source)


def read_text_file(path: str | Path, what: str = "a problem file") -> str:
    """The UTF-8 text of a file of at most :data:`MAX_FILE_BYTES` bytes (checked before reading).

    Raises ConfigError naming the file if it is missing, a folder, unreadable, too large or not
    UTF-8 text; ``what`` names what it should have been (``"a problem file"``).
    """
    source = str(path)
    try:
        data = _read_bounded(path, source)
    except FileNotFoundError:
        raise ConfigError([f"{source}: no such file"], source) from None
    except IsADirectoryError:
        raise ConfigError([f"{source}: is a folder, not {what}"], source) from None
    except OSError as error:
        raise ConfigError([f"{source}: cannot be read ({error.strerror})"], source) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError([f"{source}: is not UTF-8 text"], source) from None


def dump_problem(problem: Problem) -> str:
    """The problem as YAML with every default filled in (what ``config.resolved.yaml`` holds).

    Parameters
    ----------
    problem : Problem

    Returns
    -------
    str
        YAML text that :func:`load_problem` reads back into an equal problem.
    """
    header = "# flexbvp problem with every default filled in\n"
    return header + yaml.dump(problem.to_dict(), Dumper=_Dumper, sort_keys=False)


class _Dumper(yaml.SafeDumper):
    """SafeDumper writing a list of numbers on one line (so a matrix reads row by row)."""


def _represent_list(dumper: yaml.SafeDumper, data: list) -> yaml.Node:
    flow = not any(isinstance(item, (list, dict)) for item in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_Dumper.add_representer(list, _represent_list)

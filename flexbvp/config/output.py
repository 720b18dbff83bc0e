"""The problem's ``name`` and the ``output`` section: where results go, and names the file
system can hold."""

from __future__ import annotations

import re
from typing import Any

from .reader import Problems, Section, keys_of
from .schema import Output

__all__ = ["MAX_NAME_LENGTH", "check_name", "parse_output"]

_NAME_PATTERN = re.compile(r"[A-Za-z0-9._-]+")
# The longest name (bytes) of a file or folder on the usual file systems (ext4, XFS, Btrfs,
# APFS; NTFS: 255 UTF-16 units).
_NAME_MAX = 255
# Beside the output folder NAME, the run creates ``.NAME.flexbvp-lock`` and staging folders
# ``.NAME.tmp-XXXXXXXX`` (flexbvp/output_folder.py): 14 characters more than the name.
_NAME_OVERHEAD = 14
#: Longest ``name``: its output folder and the files beside it fit any usual file system.
MAX_NAME_LENGTH = _NAME_MAX - _NAME_OVERHEAD
# Names Windows gives to devices, with any extension: no file or folder can be called so there.
_RESERVED_NAMES = frozenset(
    ["CON", "PRN", "AUX", "NUL"] + [f"{port}{k}" for port in ("COM", "LPT") for k in range(1, 10)]
)


def check_name(name: str, problems: Problems) -> None:
    """``name`` is the default output folder's name: one the file system can hold."""
    if not _NAME_PATTERN.fullmatch(name) or name in (".", ".."):
        problems.add(
            "name", f"must be a folder name of letters, digits, '-', '_' and '.' (got {name!r})"
        )
    elif len(name) > MAX_NAME_LENGTH:
        problems.add(
            "name",
            f"is too long ({len(name)} characters, at most {MAX_NAME_LENGTH}): the output folder "
            f"and the lock and staging files beside it ({_NAME_OVERHEAD} characters more) must "
            f"fit the {_NAME_MAX} bytes a file system allows in a name",
        )
    elif name.split(".")[0].upper() in _RESERVED_NAMES:
        problems.add(
            "name",
            f"must not be {name!r}: {name.split('.')[0]} is a device name on Windows, where "
            "no folder can have it",
        )


def _check_directory(directory: str, problems: Problems) -> None:
    """``output.dir``: a path whose every part the file system can hold (checked here, so that
    ``check`` refuses what ``solve`` would)."""
    if not directory.strip():
        problems.add("output.dir", "must not be empty (use null for the default)")
        return
    if "\0" in directory:
        problems.add("output.dir", "must not contain a NUL character")
        return
    parts = [part for part in directory.split("/") if part]
    for k, part in enumerate(parts):
        limit = _NAME_MAX - _NAME_OVERHEAD if k == len(parts) - 1 else _NAME_MAX
        size = len(part.encode("utf-8", "surrogatepass"))
        if size > limit:
            problems.add(
                "output.dir",
                f"the folder name {part[:40]}... is {size} bytes long; at most "
                f"{limit} fit the file system"
                + (" with the lock and staging files beside it" if limit < _NAME_MAX else ""),
            )
            return


#: The rows of trajectory.csv (output.samples): the default, and the most.
SAMPLES_DEFAULT = 401
MAX_SAMPLES = 1_000_000


def parse_output(value: Any, problems: Problems) -> Output | None:
    """Where results go and what is drawn."""
    mark = problems.mark()
    sec = Section(value, "output", keys_of(Output), problems)
    directory = sec.string("dir", None)
    if directory is not None:
        _check_directory(directory, problems)
    plots = sec.boolean("plots", True)
    animate = sec.boolean("animate", False)
    periods = sec.number(
        "residual_periods", 5.0, (lambda v: 0 <= v <= 1000, "must be >= 0 and <= 1000")
    )
    samples = sec.integer(
        "samples",
        SAMPLES_DEFAULT,
        (lambda v: 2 <= v <= MAX_SAMPLES, f"must be >= 2 and <= {MAX_SAMPLES}"),
    )
    return None if problems.since(mark) else Output(directory, plots, animate, periods, samples)

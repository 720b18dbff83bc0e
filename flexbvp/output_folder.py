"""Output folders that cannot be lost, clobbered or left half-written (docs/outputs.md).

A run *claims* its output location before any derivation or solve:

1. the location is checked (not empty, parents are folders, names fit the file system, not the
   current folder or one that contains it, and an existing folder is replaced only with
   ``force`` and only if flexbvp wrote it, recognised by its :data:`MARKER` file);
2. a lock file beside the target is created and locked (:mod:`flexbvp.file_lock`: ``flock``
   where the platform has it), so a second run aimed at the same folder is refused at once; the
   kernel releases the lock if the process dies, and a link planted at the lock's path is
   refused, never written through;
3. a staging folder beside the target is created, which proves the location writable.

Results are written into the staging folder and renamed into place by :meth:`Claim.commit`;
:meth:`Claim.release` (always called, also on errors and signals) removes the staging folder,
the lock and any parent folders the claim created, so nothing is left behind but the finished
folder (or the old one, untouched).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import tempfile
from contextlib import contextmanager
from pathlib import Path

from ._version import __version__
from .exceptions import OutputLocationError
from .file_lock import FileLock, LockBusy, UnsafeLockFile

#: The file that marks a folder as written by flexbvp (``--force`` replaces only such folders).
MARKER = ".flexbvp-output"
_LOCK_SUFFIX = ".flexbvp-lock"
_STAGING_INFIX = ".tmp-"
_RETIRED_INFIX = ".old-"
# mkdtemp appends 8 random characters
_RANDOM = 8
_NAME_MAX_DEFAULT = 255
#: Signals that end a run early; the CLI turns them into exceptions so cleanup runs.
STOP_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def shared_mode(is_folder: bool) -> int:
    """The mode a new file or folder gets under the current umask (0777 / 0666 masked)."""
    return (0o777 if is_folder else 0o666) & ~_umask()


def _name_max(folder: Path) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):
        return _NAME_MAX_DEFAULT


def _exists(path: Path) -> bool:
    """``path.exists()`` that answers False where the name itself is refused (too long)."""
    try:
        return path.exists() or path.is_symlink()
    except OSError:
        return False


def _deepest_existing(path: Path) -> Path:
    for candidate in (path, *path.parents):
        if _exists(candidate):
            return candidate
    return Path(path.anchor or ".")


def is_flexbvp_folder(directory: Path) -> bool:
    """True if ``directory`` holds the marker that flexbvp writes into every output folder."""
    return (Path(directory) / MARKER).is_file()


def _check_location(directory: Path, force: bool, label: str) -> None:
    """Every refusal that needs no writing, as an :class:`OutputLocationError`."""
    if str(directory).strip() == "":
        raise OutputLocationError(f"{label} must not be empty")
    absolute = Path(os.path.abspath(directory))
    name = absolute.name
    if name in ("", ".", ".."):
        raise OutputLocationError(f"{label} {directory} names no folder")
    existing = _deepest_existing(absolute.parent)
    if not existing.is_dir():
        raise OutputLocationError(f"{label} {directory}: {existing} exists and is not a folder")
    limit = _name_max(existing)
    needed = max(len(_STAGING_INFIX), len(_RETIRED_INFIX)) + _RANDOM + 1  # ".<name>.tmp-XXXXXXXX"
    for part in absolute.relative_to(existing).parts[:-1]:
        if len(part.encode()) > limit:
            raise OutputLocationError(
                f"{label} {directory}: the folder name {part[:40]}... is too long "
                f"({len(part.encode())} bytes; the file system allows {limit})"
            )
    if len(name.encode()) + needed > limit:
        raise OutputLocationError(
            f"{label} {directory}: the name {name[:40]}{'...' if len(name) > 40 else ''} "
            f"is too long ({len(name.encode())} bytes; at most {limit - needed} here); "
            "choose a shorter -o or name"
        )
    cwd = Path.cwd().resolve()
    resolved = absolute.resolve() if _exists(absolute) else absolute
    if resolved == cwd or resolved in cwd.parents:
        raise OutputLocationError(
            f"{label} {directory} is the current folder or contains it; choose a folder inside it"
        )
    if absolute.exists() or absolute.is_symlink():
        if not absolute.is_dir():
            raise OutputLocationError(f"{label} {directory} exists and is not a folder")
        if not force:
            raise OutputLocationError(
                f"{label} {directory} exists; use --force to replace it or -o to choose another"
            )
        if not is_flexbvp_folder(absolute):
            raise OutputLocationError(
                f"{label} {directory} exists and was not written by flexbvp (no {MARKER} in it); "
                "--force replaces only flexbvp's own output folders: choose another -o"
            )


def hold_lock(path: Path, where: str) -> FileLock:
    """An exclusive lock on the file ``path`` (:class:`flexbvp.file_lock.FileLock`: created if
    need be, never followed if it is a link, released if the process dies). ``where`` begins the
    messages (``output folder OUT``). Raises OutputLocationError when another run holds it or
    the path holds anything but a plain file."""
    try:
        return FileLock.acquire(path)
    except LockBusy:
        raise OutputLocationError(
            f"{where} is being written by another flexbvp run; wait for it or choose another -o"
        ) from None
    except UnsafeLockFile as error:
        raise OutputLocationError(
            f"{where}: {error}, not flexbvp's lock; remove it (nothing was written through it)"
        ) from None
    except OSError as error:
        raise OutputLocationError(
            f"{where}: cannot write in {path.parent}: {error.strerror or error}"
        ) from error


class Claim:
    """An output location held by this run; see the module docstring."""

    def __init__(self, directory: Path, kind: str):
        self.directory = Path(os.path.abspath(directory))
        self.shown = Path(directory)
        self.kind = kind
        self.staging: Path | None = None
        self.committed = False
        self._lock: FileLock | None = None
        self._lock_path = self.directory.parent / f".{self.directory.name}{_LOCK_SUFFIX}"
        self._created_parents: list[Path] = []

    # acquiring -----------------------------------------------------------------------------
    def _make_parents(self, label: str) -> None:
        missing = []
        for parent in (self.directory.parent, *self.directory.parent.parents):
            if parent.exists():
                break
            missing.append(parent)
        for parent in reversed(missing):
            try:
                parent.mkdir(mode=0o777)  # the umask applies
            except FileExistsError:
                continue
            except OSError as error:
                raise OutputLocationError(
                    f"{label} {self.shown}: cannot create {parent}: {error.strerror}"
                ) from error
            self._created_parents.append(parent)

    def acquire(self, force: bool, label: str) -> Claim:
        _check_location(self.shown, force, label)
        try:
            self._make_parents(label)
            self._lock = hold_lock(self._lock_path, f"{label} {self.shown}")
            # checked again under the lock: another run may have finished in between
            _check_location(self.shown, force, label)
            try:
                self.staging = Path(
                    tempfile.mkdtemp(
                        prefix=f".{self.directory.name}{_STAGING_INFIX}", dir=self.directory.parent
                    )
                )
            except OSError as error:
                raise OutputLocationError(
                    f"{label} {self.shown}: cannot write in {self.directory.parent}: "
                    f"{error.strerror}"
                ) from error
        except BaseException:
            self.release()
            raise
        return self

    # finishing -----------------------------------------------------------------------------
    def commit(self) -> Path:
        """Put the staged folder in place of the target (signals held off while it happens)."""
        assert self.staging is not None and not self.committed
        (self.staging / MARKER).write_text(
            json.dumps({"flexbvp_version": __version__, "kind": self.kind}) + "\n",
            encoding="utf-8",
        )
        _apply_umask(self.staging)
        with _signals_held():
            if self.directory.exists():
                retired = Path(
                    tempfile.mkdtemp(
                        prefix=f".{self.directory.name}{_RETIRED_INFIX}", dir=self.directory.parent
                    )
                )
                self.directory.rename(retired / self.directory.name)
                self.staging.rename(self.directory)
                shutil.rmtree(retired, ignore_errors=True)
            else:
                self.staging.rename(self.directory)
            self.staging = None
            self.committed = True
            self._created_parents.clear()  # they hold the result now
        return self.directory

    def release(self) -> None:
        """Remove whatever this claim made that is not a finished result. Idempotent."""
        with _signals_held():
            if self.staging is not None:
                shutil.rmtree(self.staging, ignore_errors=True)
                self.staging = None
            if self._lock is not None:
                self._lock.release()
                self._lock = None
            for parent in reversed(self._created_parents):
                try:
                    parent.rmdir()  # only if still empty
                except OSError:
                    break
            self._created_parents.clear()

    def kept(self) -> str:
        """What an interrupted run leaves: for the message that reports the interruption."""
        if self.committed:
            return f"the results were written to {self.shown}"
        if self.directory.exists():
            return f"nothing was written; {self.shown} was kept as it was"
        return "nothing was written"


def _apply_umask(folder: Path) -> None:
    """mkdtemp makes folders 0700: give the result the modes the user's umask asks for."""
    folder_mode, file_mode = shared_mode(True), shared_mode(False)
    folder.chmod(folder_mode)
    for path in folder.rglob("*"):
        if not path.is_symlink():
            path.chmod(folder_mode if path.is_dir() else file_mode)


@contextmanager
def _signals_held():
    """Delay the stop signals across a few file operations that must not be cut in half."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def claim(directory, *, force: bool = False, kind: str = "solve", label: str = "output folder"):
    """Claim ``directory`` for a run (see the module docstring); raises OutputLocationError."""
    return Claim(Path(directory), kind).acquire(force, label)


@contextmanager
def claimed(directory, *, force: bool = False, kind: str = "solve", label: str = "output folder"):
    """``with claimed(path) as c: write into c.staging`` -> committed if the block completes."""
    held = claim(directory, force=force, kind=kind, label=label)
    try:
        yield held
        held.commit()
    finally:
        held.release()

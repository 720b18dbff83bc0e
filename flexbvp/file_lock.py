"""An exclusive lock held through a file beside what it guards, safe in a folder others can write.

Three mechanisms, the first the platform has:

- ``fcntl.flock`` (Linux, macOS, the BSDs): the kernel releases the lock when the process dies;
- ``msvcrt.locking`` (Windows): the same, on the file's first byte;
- the file's exclusive creation alone (``O_CREAT | O_EXCL``), anywhere else: the file records
  the holder's process id, and a file whose process is gone is stale and removed.

The lock file is opened without following a symbolic link and used only if it is a regular file
with one name: a link planted at its path is refused, never written through, so the file it
points to is left untouched. The holder removes the file when it is done.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

try:
    import fcntl
except ImportError:  # Windows, or a Python built without it
    fcntl = None
try:
    import msvcrt
except ImportError:
    msvcrt = None

__all__ = ["FileLock", "LockBusy", "UnsafeLockFile", "mechanism"]

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_NONBLOCK = getattr(os, "O_NONBLOCK", 0)  # a named pipe planted at the path must not block
_BINARY = getattr(os, "O_BINARY", 0)
_FLAGS = os.O_RDWR | _NOFOLLOW | _NONBLOCK | _BINARY
_MODE = 0o644
# errors that open(O_NOFOLLOW) raises on a symbolic link (Linux and macOS: ELOOP; FreeBSD: EMLINK)
_LINK_ERRORS = {errno.ELOOP, getattr(errno, "EMLINK", errno.ELOOP)}
_BUSY_ERRORS = {errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES, getattr(errno, "EDEADLK", -1)}
_PID_BYTES = 32


class LockBusy(Exception):
    """Another process holds the lock."""


class UnsafeLockFile(Exception):
    """The lock path holds something other than a plain file (a link, a pipe, a folder)."""


def mechanism() -> str:
    """``"flock"``, ``"msvcrt"`` or ``"exclusive-create"``: what :class:`FileLock` uses here."""
    if fcntl is not None:
        return "flock"
    if msvcrt is not None:
        return "msvcrt"
    return "exclusive-create"


def _what_is(path: Path) -> str:
    try:
        mode = path.lstat().st_mode
    except OSError:
        return "not a regular file"
    if stat.S_ISLNK(mode):
        return "a symbolic link"
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a named pipe"
    if stat.S_ISREG(mode):
        return "a file with more than one name (a hard link)"
    return "not a regular file"


def _check_plain(fd: int, path: Path) -> None:
    """Refuse (closing ``fd``) anything but a regular file with a single name."""
    status = os.fstat(fd)
    if not stat.S_ISREG(status.st_mode) or status.st_nlink != 1:
        os.close(fd)
        raise UnsafeLockFile(f"the lock file {path} is {_what_is(path)}")


def _open(path: Path, exclusive: bool) -> int | None:
    """A descriptor of the lock file, created if need be; None if it vanished meanwhile.

    With ``exclusive`` an existing file is not opened: FileExistsError."""
    try:
        fd = os.open(path, _FLAGS | os.O_CREAT | os.O_EXCL, _MODE)
    except FileExistsError:
        if exclusive:
            raise
        try:
            fd = os.open(path, _FLAGS)
        except FileNotFoundError:
            return None  # removed by its holder between the two opens: try again
        except OSError as error:
            if error.errno in _LINK_ERRORS or error.errno == errno.EISDIR:
                raise UnsafeLockFile(f"the lock file {path} is {_what_is(path)}") from None
            raise
    except OSError as error:
        if error.errno in _LINK_ERRORS or error.errno == errno.EISDIR:
            raise UnsafeLockFile(f"the lock file {path} is {_what_is(path)}") from None
        raise
    _check_plain(fd, path)
    return fd


def _still_named(fd: int, path: Path) -> bool:
    try:
        return os.path.samestat(os.fstat(fd), os.lstat(path))
    except FileNotFoundError:
        return False


def _record_pid(fd: int) -> None:
    os.ftruncate(fd, 0)
    os.lseek(fd, 0, os.SEEK_SET)
    os.write(fd, f"{os.getpid()}\n".encode())


def _alive(pid: int) -> bool:
    if os.name == "nt":  # os.kill would end the process there: never call a lock stale
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


class FileLock:
    """An exclusive lock on ``path`` held by this process until :meth:`release`.

    :meth:`acquire` raises :class:`LockBusy` when another process holds it,
    :class:`UnsafeLockFile` when the path holds anything but a plain file, and OSError when
    the folder cannot be written.
    """

    def __init__(self, path: Path, fd: int, how: str):
        self.path = Path(path)
        self._fd: int | None = fd
        self._how = how

    @classmethod
    def acquire(cls, path) -> FileLock:
        path = Path(path)
        how = mechanism()
        if how == "exclusive-create":
            return cls(path, _acquire_by_creation(path), how)
        while True:
            fd = _open(path, exclusive=False)
            if fd is None:
                continue
            try:
                if how == "flock":
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                else:
                    os.lseek(fd, 0, os.SEEK_SET)
                    msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
            except OSError as error:
                os.close(fd)
                if error.errno in _BUSY_ERRORS:
                    raise LockBusy(str(path)) from None
                raise
            # the holder before us removes the file when done: a lock on a file that was removed
            # in between guards nothing, so it is taken again on the file now there
            if _still_named(fd, path):
                _record_pid(fd)
                return cls(path, fd, how)
            os.close(fd)

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        """Remove the lock file (if it is still ours) and let the lock go. Idempotent."""
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        if self._how == "msvcrt":
            # Windows removes no open file: unlock and close first
            try:
                os.lseek(fd, 0, os.SEEK_SET)
                msvcrt.locking(fd, msvcrt.LK_UNLCK, 1)
            finally:
                os.close(fd)
            try:
                self.path.unlink()
            except OSError:
                pass
            return
        try:
            if _still_named(fd, self.path):
                self.path.unlink()
        finally:
            os.close(fd)


def _acquire_by_creation(path: Path) -> int:
    """The lock as the file's exclusive creation; a file left by a dead process is removed."""
    for _ in range(3):
        try:
            fd = _open(path, exclusive=True)
        except FileExistsError:
            if not _remove_if_stale(path):
                raise LockBusy(str(path)) from None
            continue
        _record_pid(fd)
        return fd
    raise LockBusy(str(path))


def _remove_if_stale(path: Path) -> bool:
    """Remove the lock file at ``path`` if the process it names has ended; True if removed."""
    try:
        fd = os.open(path, os.O_RDONLY | _NOFOLLOW | _NONBLOCK | _BINARY)
    except FileNotFoundError:
        return True  # gone already: try again
    except OSError as error:
        if error.errno in _LINK_ERRORS:
            raise UnsafeLockFile(f"the lock file {path} is {_what_is(path)}") from None
        raise
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise UnsafeLockFile(f"the lock file {path} is {_what_is(path)}")
        text = os.read(fd, _PID_BYTES).decode("ascii", "replace").strip()
        if not text.isdigit() or _alive(int(text)):
            return False  # being written right now, or held
        if _still_named(fd, path):
            path.unlink()
        return True
    finally:
        os.close(fd)

"""On-disk cache of generated modules, keyed by a content hash.

The key hashes what the generated code depends on: a *recipe* (the arm's structure and the
task's shape, as canonical text), the flexbvp version, the SymPy version and the source of the
modules that derive and print the expressions. Editing the derivation therefore makes every
old entry stale by itself. A cache hit needs neither SymPy nor the derivation.

Each entry is a real ``.py`` file whose first lines record the key and a SHA-256 of the body;
an entry whose key or checksum does not match (stale, truncated, edited) is regenerated, never
imported. Writes go to a temporary file that is renamed into place, so a crash cannot leave a
half-written entry behind.

The checksum proves an entry whole, not who wrote it, so code is run only from a folder and a
file no other user can have written: a cache folder owned by someone else or writable by other
users is left alone (a :class:`~flexbvp.exceptions.CacheWarning`, then a private cache), and an
entry is used only if it is a regular file of this user's, of bounded size, read without
following links or waiting on pipes; the text checked is the text run.
"""

from __future__ import annotations

import errno
import functools
import hashlib
import importlib.util
import os
import re
import stat
import sys
import tempfile
import types
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

from .._version import __version__
from ..exceptions import CacheError, CacheWarning

_MAGIC = "# flexbvp generated module: do not edit (regenerated when stale)"


def cache_dir() -> Path:
    """``FLEXBVP_CACHE_DIR`` if set, else the user's cache folder (XDG, macOS, Windows).

    Code is imported from it only if nobody else can write there (:func:`usable_cache_dir`)."""
    configured = os.environ.get("FLEXBVP_CACHE_DIR")
    if configured:
        return Path(configured).expanduser()
    return default_cache_dir()


def default_cache_dir() -> Path:
    """The user's own cache folder: ``flexbvp`` in the XDG, macOS or Windows cache folder."""
    if sys.platform == "win32":
        base = Path(os.environ.get("LOCALAPPDATA", Path.home() / "AppData" / "Local"))
    elif sys.platform == "darwin":
        base = Path.home() / "Library" / "Caches"
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "flexbvp"


# The key is computed for every arm and every problem (a sweep's check builds one per point):
# what it reads from disk is read again only when the file changed.
_fingerprints: dict[tuple, str] = {}


def _fingerprint(sources: Sequence[Path]) -> str:
    stamps = []
    for path in map(Path, sources):
        try:
            status = path.stat()
            stamps.append((str(path), status.st_ino, status.st_size, status.st_mtime_ns))
        except OSError:
            stamps.append((str(path), None))
    stamps = tuple(stamps)
    if stamps not in _fingerprints:
        digest = hashlib.sha256()
        for path in map(Path, sources):
            digest.update(path.name.encode())
            digest.update(path.read_bytes() if path.exists() else b"<missing>")
        _fingerprints[stamps] = digest.hexdigest()
    return _fingerprints[stamps]


@functools.cache
def _sympy_version() -> str:
    """SymPy's version, read from the ``release.py`` beside its package without importing it:
    the installed distribution's metadata (importlib.metadata) costs every cache hit, and so
    every ``flexbvp check``, some 30 ms. The metadata only when that file does not say."""
    spec = importlib.util.find_spec("sympy")
    if spec is not None and spec.origin:
        try:
            release = (Path(spec.origin).parent / "release.py").read_text(encoding="utf-8")
        except OSError:
            release = ""
        found = re.search(r"""^__version__\s*=\s*["']([^"']+)["']""", release, re.MULTILINE)
        if found:
            return found.group(1)
    from importlib import metadata

    try:
        return metadata.version("sympy")
    except metadata.PackageNotFoundError:  # pragma: no cover - sympy is a dependency
        return "unknown"


def cache_key(kind: str, recipe: str, sources: Sequence[Path] = ()) -> str:
    """SHA-256 over the recipe, the versions and the source files that generate the code."""
    digest = hashlib.sha256()
    for part in (kind, recipe, __version__, _sympy_version(), _fingerprint(sources)):
        digest.update(part.encode())
        digest.update(b"\0")
    return digest.hexdigest()


def _body_checksum(body: str) -> str:
    return hashlib.sha256(body.encode()).hexdigest()


# ----------------------------------------------------------------------------- whom to trust
# The checksum beside the code proves an entry whole, not who wrote it: whoever can write the
# code can write its checksum. So code is imported only from a folder and a file that nobody but
# this user (or root) can have written. Windows has no owner ids or mode bits to test (its
# access lists protect the user's own cache folder); there every folder is trusted.
_CHECKS_OWNERS = hasattr(os, "getuid")
_OTHERS_WRITE = stat.S_IWGRP | stat.S_IWOTH


def _trusted_owner(uid: int) -> bool:
    return uid in (os.getuid(), 0)


def _why_untrusted(status: os.stat_result) -> str | None:
    """Why a file or folder with ``status`` may hold what another user wrote, or None."""
    if not _CHECKS_OWNERS:
        return None
    if not _trusted_owner(status.st_uid):
        return f"owned by another user (uid {status.st_uid})"
    if status.st_mode & _OTHERS_WRITE:
        return f"writable by other users (mode {stat.S_IMODE(status.st_mode):04o})"
    return None


def _replaceable_by_others(folder: Path) -> Path | None:
    """A folder at or above ``folder`` in which another user could rename what we made, or None.

    Such a folder is writable by every user without the sticky bit (``/tmp`` has it)."""
    absolute = Path(os.path.abspath(folder))
    chains = {absolute, *absolute.parents}
    try:
        resolved = absolute.resolve()
        chains |= {resolved, *resolved.parents}
    except OSError:
        pass
    for above in sorted(chains, key=lambda path: len(path.parts)):
        try:
            mode = above.stat().st_mode
        except OSError:
            continue  # not there yet: made by us
        if mode & stat.S_IWOTH and not mode & stat.S_ISVTX:
            return above
    return None


def _folder_problem(folder: Path) -> str | None:
    """Why code in ``folder`` must not be imported, or None (also when it does not exist yet)."""
    if not _CHECKS_OWNERS:
        return None
    try:
        status = folder.stat()
    except OSError:
        status = None  # not there yet, or not a folder: reported when it is written to
    if status is not None:
        if not stat.S_ISDIR(status.st_mode):
            return None  # reported when it is written to, as a folder that cannot be made
        why = _why_untrusted(status)
        if why:
            return why
    above = _replaceable_by_others(folder.parent)
    if above is not None:
        return f"inside {above}, where every user can rename what another made"
    return None


_temporary_caches: list[tempfile.TemporaryDirectory] = []


def _private_cache(base: Path) -> Path:
    """A cache folder only this user can write, for when ``base`` cannot be trusted: the
    sub-folder ``private-<uid>`` of ``base`` (made 0700) if nobody else can rename it, else the
    user's own default cache, else a temporary folder removed at exit."""
    candidates = []
    try:
        mode = base.stat().st_mode
    except OSError:
        mode = None
    # a sub-folder is ours to keep only where no one else may rename entries: a folder only we
    # write, or one with the sticky bit (as /tmp), inside folders that are safe in turn
    if (
        mode is not None
        and (not mode & _OTHERS_WRITE or mode & stat.S_ISVTX)
        and _replaceable_by_others(base) is None
    ):
        candidates.append(base / f"private-{os.getuid()}")
    default = default_cache_dir()
    if Path(os.path.abspath(default)) != Path(os.path.abspath(base)):
        candidates.append(default)
    for candidate in candidates:
        try:
            candidate.mkdir(mode=0o700, parents=True, exist_ok=True)
        except OSError:
            continue
        if candidate.is_dir() and _folder_problem(candidate) is None:
            return candidate
    if not _temporary_caches:
        _temporary_caches.append(tempfile.TemporaryDirectory(prefix="flexbvp-cache-"))
    return Path(_temporary_caches[0].name)


def usable_cache_dir() -> Path:
    """:func:`cache_dir`, or a private cache with a :class:`CacheWarning` if others could have
    written code into it (a folder not owned by this user, or writable by other users)."""
    base = cache_dir()
    problem = _folder_problem(base)
    if problem is None:
        return base
    private = _private_cache(base)
    warnings.warn(
        f"the code cache {base} is {problem}: code found there could have been planted by "
        f"another user, so none of it is imported; using the private cache {private} instead "
        f"(chmod go-w, or set FLEXBVP_CACHE_DIR to a folder of your own)",
        CacheWarning,
        stacklevel=3,
    )
    return private


# ----------------------------------------------------------------------------- reading entries
#: The largest entry read; a generated module of the largest arm is well below it.
MAX_ENTRY_BYTES = 64 * 2**20
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_NONBLOCK = getattr(os, "O_NONBLOCK", 0)  # a named pipe at the path must not block the read
_BINARY = getattr(os, "O_BINARY", 0)
_LINK_ERRORS = {errno.ELOOP, getattr(errno, "EMLINK", errno.ELOOP)}


def _kind_of(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "a named pipe"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _read_entry(path: Path) -> tuple[str | None, str | None]:
    """``(text, None)`` of the entry at ``path``, or ``(None, why it cannot be used)``.

    The file is opened without following a link and without waiting on a pipe, must be a
    regular file this user (or root) owns and others cannot write, and is read up to
    :data:`MAX_ENTRY_BYTES`: a planted link to ``/dev/zero`` or a pipe is refused at once."""
    try:
        fd = os.open(path, os.O_RDONLY | _NOFOLLOW | _NONBLOCK | _BINARY)
    except OSError as error:
        if error.errno in _LINK_ERRORS:
            return None, "a symbolic link, not a file written by flexbvp"
        return None, f"unreadable ({error.strerror or error})"
    with os.fdopen(fd, "rb") as stream:
        status = os.fstat(fd)
        if not stat.S_ISREG(status.st_mode):
            return None, _kind_of(status.st_mode)
        why = _why_untrusted(status)
        if why:
            return None, why
        data = stream.read(MAX_ENTRY_BYTES + 1)
    if len(data) > MAX_ENTRY_BYTES:
        return None, f"larger than any generated module ({MAX_ENTRY_BYTES} bytes at most)"
    try:
        return data.decode("utf-8"), None
    except UnicodeDecodeError:
        return None, "unreadable (not UTF-8 text)"


def _entry_problem(text: str, key: str) -> str | None:
    """Why the entry ``text`` cannot be used under ``key``, or None if it is valid."""
    lines = text.split("\n", 3)
    if len(lines) < 4 or lines[0] != _MAGIC:
        return "not a flexbvp cache entry"
    if lines[1] != f"# key: {key}":
        return "stale (its key does not match)"
    if lines[2] != f"# body-sha256: {_body_checksum(lines[3])}":
        return "corrupt (its checksum does not match)"
    return None


@functools.lru_cache(maxsize=64)
def _compiled(text: str, filename: str):
    # the same checked text compiles to the same code: compiled once per process
    return compile(text, filename, "exec")


def _module_from_text(text: str, path: Path, name: str):
    """A new module whose source is ``text``: the very text that was checked is run, never the
    file read again (nor a compiled copy beside it), so it cannot be swapped in between."""
    module = types.ModuleType(name)
    module.__file__ = str(path)
    exec(_compiled(text, str(path)), module.__dict__)  # noqa: S102 - our checked entry
    return module


def _entry_mode() -> int:
    """0644 under the umask: readable by whoever the user shares with, writable by nobody else
    (an entry others can write would not be trusted again)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask & ~_OTHERS_WRITE


def _write_atomically(path: Path, text: str) -> None:
    try:
        # a cache folder flexbvp makes is never writable by others, whatever the umask
        path.parent.mkdir(mode=0o755, parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".py")
    except OSError as error:
        raise CacheError(
            f"cannot write to the code cache {path.parent}: {error}; "
            "set FLEXBVP_CACHE_DIR to a writable folder"
        ) from error
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(text)
        # mkstemp makes the file 0600: a cache read by others needs the mode the umask asks for
        os.chmod(temporary, _entry_mode())
        os.replace(temporary, path)
    except OSError as error:
        Path(temporary).unlink(missing_ok=True)
        raise CacheError(
            f"cannot write the cache entry {path}: {error.strerror or error}"
        ) from error
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def load_or_generate(
    kind: str,
    recipe: str,
    generate: Callable[[], str],
    progress: Callable[[str], None] | None = None,
    *,
    sources: Sequence[Path] = (),
):
    """The generated module for ``(kind, recipe)``, from the cache or freshly generated.

    Parameters
    ----------
    kind : str
        A short label (``"arm"``, ``"ocp"``) used in the file name and the key.
    recipe : str
        Canonical text of everything the generated code depends on.
    generate : callable
        ``generate() -> source`` (module source without the header); called on a miss only.
    progress : callable, optional
        Receives one-line messages (hit, miss, regenerated).
    sources : sequence of Path
        The files whose content decides the generated code (the derivation and the printer):
        part of the key, so that editing one makes every old entry stale. The caller names
        them; this module knows nothing of what it caches.

    Returns
    -------
    module, bool
        The imported module and whether it came from the cache.
    """
    say = progress or (lambda message: None)
    key = cache_key(kind, recipe, sources)
    path = usable_cache_dir() / f"{kind}-{key[:40]}.py"
    module_name = f"flexbvp_generated_{kind}_{key[:16]}"
    if path.is_dir() and not path.is_symlink():
        raise CacheError(
            f"the cache entry {path} is a folder, not a file; remove it "
            "(or set FLEXBVP_CACHE_DIR to another cache folder)"
        )
    if path.exists() or path.is_symlink():
        text, problem = _read_entry(path)
        problem = problem or _entry_problem(text, key)
        if problem is None:
            say(f"{kind} code: cache hit ({path.name})")
            return _module_from_text(text, path, module_name), True
        say(f"{kind} code: cache entry {path.name} is {problem}; regenerating")
    else:
        say(f"{kind} code: not cached; deriving with SymPy")
    body = generate()
    text = f"{_MAGIC}\n# key: {key}\n# body-sha256: {_body_checksum(body)}\n{body}"
    _write_atomically(path, text)
    say(f"{kind} code: generated and cached ({path.name})")
    return _module_from_text(text, path, module_name), False

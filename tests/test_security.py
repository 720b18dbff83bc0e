"""What another user of the machine can plant must not be written through, run or waited on.

- a link, hard link or pipe planted at an output folder's lock path (``.OUT.flexbvp-lock``) or a
  sweep's is refused: the file it points to is left untouched and nothing is left behind;
- code in a code cache that another user could have written (a folder writable by others or not
  the user's, an entry writable by others or owned by someone else) is never run, even when its
  key and checksum are right (whoever writes the code can write its checksum);
- a cache entry that is a link to ``/dev/zero``, a named pipe or an oversized file is regenerated
  at once, without reading it whole or waiting on it.

Each planted module, if run, would create a marker file; the tests assert it never appears, and
a control shows the same plant *is* run from a private folder (so the plant itself is valid).
"""

from __future__ import annotations

import hashlib
import os
import stat
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from cli_helpers import example_file, run

import flexbvp.planner
import flexbvp.search.solve
from flexbvp.codegen import cache
from flexbvp.codegen.cache import cache_key, load_or_generate
from flexbvp.exceptions import CacheWarning, OutputLocationError
from flexbvp.output_folder import claim

MAGIC = "# flexbvp generated module: do not edit (regenerated when stale)"
POSIX = hasattr(os, "getuid")
needs_posix = pytest.mark.skipif(not POSIX, reason="owners and mode bits are POSIX")
ANOTHER_UID = 54321


@pytest.fixture
def no_solve(monkeypatch):
    def reached(*args, **kwargs):
        raise AssertionError("the run got past the output checks")

    monkeypatch.setattr(flexbvp.search.solve, "solve", reached)
    monkeypatch.setattr(flexbvp.planner, "build", reached)


def everything(folder):
    return sorted(str(p.relative_to(folder)) for p in Path(folder).rglob("*"))


# ----------------------------------------------------------------------------- lock files


@needs_posix
def test_a_link_planted_at_the_lock_path_leaves_its_target_untouched(tmp_path, no_solve):
    config = example_file(tmp_path)
    precious = tmp_path / "precious.txt"
    precious.write_text("years of work\n", encoding="utf-8")
    lock = tmp_path / ".out.flexbvp-lock"
    lock.symlink_to(precious)
    code, out, err = run(["solve", str(config), "-o", str(tmp_path / "out")])
    assert code == 2 and out == ""
    assert err == (
        f"error: output folder {tmp_path / 'out'}: the lock file {lock} is a symbolic link, "
        "not flexbvp's lock; remove it (nothing was written through it)\n"
    )
    assert precious.read_text(encoding="utf-8") == "years of work\n"
    assert lock.is_symlink()  # left for the user to look at, not removed behind their back
    assert everything(tmp_path) == [
        ".out.flexbvp-lock",
        "paper-joint-velocity.yaml",
        "precious.txt",
    ]


@needs_posix
def test_a_dangling_link_at_the_lock_path_creates_nothing_where_it_points(tmp_path):
    aimed_at = tmp_path / "elsewhere" / "created-by-the-lock"
    aimed_at.parent.mkdir()
    lock = tmp_path / ".out.flexbvp-lock"
    lock.symlink_to(aimed_at)
    with pytest.raises(OutputLocationError, match=r"the lock file .* is a symbolic link"):
        claim(tmp_path / "out")
    assert not aimed_at.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.flexbvp-lock", "elsewhere"]


@needs_posix
def test_a_hard_link_at_the_lock_path_is_not_truncated(tmp_path):
    precious = tmp_path / "precious.txt"
    precious.write_text("years of work\n", encoding="utf-8")
    os.link(precious, tmp_path / ".out.flexbvp-lock")
    with pytest.raises(OutputLocationError, match=r"is a file with more than one name"):
        claim(tmp_path / "out")
    assert precious.read_text(encoding="utf-8") == "years of work\n"


@needs_posix
def test_a_pipe_at_the_lock_path_is_refused_without_waiting(tmp_path):
    os.mkfifo(tmp_path / ".out.flexbvp-lock")
    began = time.monotonic()
    with pytest.raises(OutputLocationError, match=r"the lock file .* is a named pipe"):
        claim(tmp_path / "out")
    assert time.monotonic() - began < 5


@needs_posix
def test_a_link_at_the_sweep_lock_leaves_its_target_untouched(tmp_path):
    from flexbvp.sweep import load_sweep, run_sweep

    example_file(tmp_path, "paper-joint-velocity", extra="output: {plots: false}\n")
    sweep_path = tmp_path / "sweep.yaml"
    sweep_path.write_text(
        "base: paper-joint-velocity.yaml\nvary:\n  task.t_final: [2.0]\n", encoding="utf-8"
    )
    out = tmp_path / "out"
    (out / "points").mkdir(parents=True)
    precious = tmp_path / "precious.txt"
    precious.write_text("years of work\n", encoding="utf-8")
    (out / ".flexbvp-sweep-lock").symlink_to(precious)
    with pytest.raises(OutputLocationError, match=r"the lock file .* is a symbolic link"):
        run_sweep(load_sweep(sweep_path), out, workers=1, plots=False, check=False)
    assert precious.read_text(encoding="utf-8") == "years of work\n"


# ----------------------------------------------------------------------------- planted code


def planted_entry(kind: str, recipe: str, marker: Path, sources=()) -> str:
    """A cache entry with the right key and checksum whose code creates ``marker`` when run."""
    key = cache_key(kind, recipe, sources)
    body = f"open({str(marker)!r}, 'w').close()\nVALUE = 'planted'\n"
    checksum = hashlib.sha256(body.encode()).hexdigest()
    return f"{MAGIC}\n# key: {key}\n# body-sha256: {checksum}\n{body}"


def plant(folder: Path, kind: str, recipe: str, marker: Path) -> Path:
    key = cache_key(kind, recipe)
    path = folder / f"{kind}-{key[:40]}.py"
    path.write_text(planted_entry(kind, recipe, marker), encoding="utf-8")
    path.chmod(0o644)
    return path


def genuine():
    return "VALUE = 'generated'\n"


@pytest.fixture
def shared(tmp_path, monkeypatch):
    """A cache folder that the test makes shared in one way or another, and a marker path."""
    folder = tmp_path / "shared-cache"
    folder.mkdir(mode=0o755)
    monkeypatch.setenv("FLEXBVP_CACHE_DIR", str(folder))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "home-cache"))
    return folder, tmp_path / "PLANTED-CODE-RAN"


@needs_posix
def test_the_plant_is_valid_it_runs_from_a_private_folder(shared):
    # the control of the tests below: the same plant in the user's own 0755 folder is a hit
    folder, marker = shared
    plant(folder, "probe", "recipe", marker)
    module, hit = load_or_generate("probe", "recipe", genuine)
    assert hit and module.VALUE == "planted" and marker.exists()


@needs_posix
@pytest.mark.parametrize("mode", [0o777, 0o1777, 0o775])
def test_planted_code_in_a_cache_writable_by_others_is_not_run(shared, mode):
    folder, marker = shared
    plant(folder, "probe", "recipe", marker)
    folder.chmod(mode)
    with pytest.warns(CacheWarning) as caught:
        module, hit = load_or_generate("probe", "recipe", genuine)
    assert not marker.exists(), "planted code was run"
    assert (hit, module.VALUE) == (False, "generated")
    (warning,) = caught
    message = str(warning.message)
    assert message.startswith(
        f"the code cache {folder} is writable by other users (mode {mode:04o}): code found there "
        "could have been planted by another user, so none of it is imported; using the private "
        "cache "
    )
    private = Path(message.split("using the private cache ")[1].split(" instead")[0])
    if mode & stat.S_ISVTX:
        # nobody can rename a sub-folder of ours in a sticky folder
        assert private == folder / f"private-{os.getuid()}"
    else:  # anyone who may write there could rename it: the user's own default cache
        assert private == cache.default_cache_dir()
    assert stat.S_IMODE(private.stat().st_mode) & 0o077 == 0
    assert private.stat().st_uid == os.getuid()
    # the next run finds its own entry in the private cache, and still never the planted one
    with pytest.warns(CacheWarning):
        module, hit = load_or_generate("probe", "recipe", genuine)
    assert (hit, module.VALUE, marker.exists()) == (True, "generated", False)


@needs_posix
def test_a_cache_folder_owned_by_another_user_is_not_imported_from(shared):
    if os.getuid() != 0:
        pytest.skip("giving a folder to another user needs root")
    folder, marker = shared
    plant(folder, "probe", "recipe", marker)
    os.chown(folder, ANOTHER_UID, -1)
    with pytest.warns(CacheWarning, match=rf"is owned by another user \(uid {ANOTHER_UID}\)"):
        module, hit = load_or_generate("probe", "recipe", genuine)
    assert (hit, module.VALUE, marker.exists()) == (False, "generated", False)


@needs_posix
def test_a_cache_inside_a_folder_anyone_can_rename_in_is_not_trusted(tmp_path, monkeypatch):
    # a world-writable parent without the sticky bit: anyone can swap our folder for theirs
    parent = tmp_path / "open"
    parent.mkdir()
    parent.chmod(0o777)
    folder = parent / "cache"
    folder.mkdir(mode=0o755)
    monkeypatch.setenv("FLEXBVP_CACHE_DIR", str(folder))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "home-cache"))
    marker = tmp_path / "PLANTED-CODE-RAN"
    plant(folder, "probe", "recipe", marker)
    with pytest.warns(CacheWarning, match=rf"is inside {parent}, where every user can rename"):
        module, hit = load_or_generate("probe", "recipe", genuine)
    assert (hit, module.VALUE, marker.exists()) == (False, "generated", False)
    # the private cache is not a sub-folder of the unsafe one but the user's own default
    assert cache.default_cache_dir().is_dir()


@needs_posix
@pytest.mark.parametrize("how", ["writable by others", "owned by another user"])
def test_a_planted_entry_in_a_trusted_folder_is_regenerated_not_run(shared, how):
    folder, marker = shared
    path = plant(folder, "probe", "recipe", marker)
    if how == "writable by others":
        path.chmod(0o666)
        expected = "writable by other users (mode 0666)"
    else:
        if os.getuid() != 0:
            pytest.skip("giving a file to another user needs root")
        os.chown(path, ANOTHER_UID, -1)
        expected = f"owned by another user (uid {ANOTHER_UID})"
    messages = []
    module, hit = load_or_generate("probe", "recipe", genuine, messages.append)
    assert (hit, module.VALUE, marker.exists()) == (False, "generated", False)
    assert messages[0] == f"probe code: cache entry {path.name} is {expected}; regenerating"
    assert stat.S_IMODE(path.stat().st_mode) & 0o022 == 0 and path.stat().st_uid == os.getuid()


@needs_posix
def test_a_planted_arm_module_in_a_world_writable_cache_is_not_run(shared):
    # the real entry point: an arm built with a planted module under the arm's own key
    from flexbvp.config import Link, Robot
    from flexbvp.model.arm import Arm
    from flexbvp.model.generated_code import ARM_CODE_SOURCES
    from flexbvp.model.links import link_properties
    from flexbvp.model.structure import arm_structure

    folder, marker = shared
    robot = Robot(links=(Link(length=1.0, mass_per_length=1.0),))
    structure = arm_structure(
        [link_properties(link) for link in robot.links],
        robot.gravity,
        robot.payload.mass,
        robot.payload.inertia,
    )
    recipe = structure.to_json()
    key = cache_key("arm", recipe, ARM_CODE_SOURCES)
    (folder / f"arm-{key[:40]}.py").write_text(
        planted_entry("arm", recipe, marker, ARM_CODE_SOURCES), encoding="utf-8"
    )
    folder.chmod(0o777)
    with pytest.warns(CacheWarning):
        arm = Arm(robot)
    assert not marker.exists(), "planted code was run"
    assert arm.cache_hit is False


@needs_posix
def test_the_cli_says_the_cache_warning_in_one_line(tmp_path, monkeypatch):
    folder = tmp_path / "shared-cache"
    folder.mkdir()
    folder.chmod(0o1777)
    monkeypatch.setenv("FLEXBVP_CACHE_DIR", str(folder))
    config = example_file(tmp_path, "paper-joint-velocity")
    code, out, err = run(["inspect", str(config), "--json"])
    assert code == 0, err
    (line,) = [line for line in err.splitlines() if line.startswith("warning:")]
    assert line.startswith(f"warning: the code cache {folder} is writable by other users")
    assert "Traceback" not in err and "CacheWarning" not in err


# ----------------------------------------------------------------------------- entries that are
# not files


RELOAD = textwrap.dedent(
    """
    import sys, time
    from flexbvp.codegen.cache import load_or_generate
    began = time.monotonic()
    messages = []
    module, hit = load_or_generate("probe", "recipe", lambda: "VALUE = 7\\n", messages.append)
    print(hit, module.VALUE, round(time.monotonic() - began, 3))
    print(messages[0])
    """
)


def reload_in_a_subprocess(folder: Path) -> list[str]:
    """Load the entry in a fresh process with a memory limit; a hang or a huge read fails."""

    def limit_memory():  # 2 GB of address space: reading /dev/zero whole would exceed it
        import resource

        resource.setrlimit(resource.RLIMIT_AS, (2 * 2**30, 2 * 2**30))

    done = subprocess.run(
        [sys.executable, "-c", RELOAD],
        env=dict(os.environ, FLEXBVP_CACHE_DIR=str(folder)),
        capture_output=True,
        text=True,
        timeout=60,
        preexec_fn=limit_memory,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.splitlines()


def entry_path(folder: Path) -> Path:
    return folder / f"probe-{cache_key('probe', 'recipe')[:40]}.py"


@needs_posix
@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="needs /dev/zero")
def test_an_entry_linked_to_dev_zero_is_regenerated_at_once(tmp_path):
    folder = tmp_path / "cache"
    folder.mkdir()
    entry_path(folder).symlink_to("/dev/zero")
    result, message = reload_in_a_subprocess(folder)
    hit, value, seconds = result.split()
    assert (hit, value) == ("False", "7") and float(seconds) < 5
    assert message.endswith("is a symbolic link, not a file written by flexbvp; regenerating")
    assert entry_path(folder).is_file() and not entry_path(folder).is_symlink()


@needs_posix
def test_an_entry_that_is_a_named_pipe_is_regenerated_at_once(tmp_path):
    folder = tmp_path / "cache"
    folder.mkdir()
    os.mkfifo(entry_path(folder))
    result, message = reload_in_a_subprocess(folder)
    hit, value, seconds = result.split()
    assert (hit, value) == ("False", "7") and float(seconds) < 5
    assert message.endswith("is a named pipe; regenerating")
    assert entry_path(folder).is_file()


def test_an_oversized_entry_is_not_read_whole(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    folder.mkdir()
    monkeypatch.setenv("FLEXBVP_CACHE_DIR", str(folder))
    monkeypatch.setattr(cache, "MAX_ENTRY_BYTES", 4096)
    entry_path(folder).write_text("#" * 100_000, encoding="utf-8")
    messages = []
    module, hit = load_or_generate("probe", "recipe", lambda: "VALUE = 7\n", messages.append)
    assert (hit, module.VALUE) == (False, 7)
    assert messages[0].endswith(
        "is larger than any generated module (4096 bytes at most); regenerating"
    )


def test_the_checked_text_is_what_runs_no_compiled_copy_is_kept(tmp_path, monkeypatch):
    # a __pycache__ beside the entries would be a second copy of the code, unchecked
    folder = tmp_path / "cache"
    monkeypatch.setenv("FLEXBVP_CACHE_DIR", str(folder))
    load_or_generate("probe", "recipe", lambda: "VALUE = 7\n")
    module, hit = load_or_generate("probe", "recipe", lambda: "VALUE = 7\n")
    assert hit and module.VALUE == 7
    assert [p.name for p in folder.iterdir()] == [entry_path(folder).name]


# ----------------------------------------------------------------------------- a sweep's base

SECRETS = {
    "credentials": "[default]\naws_access_key_id = AKIA-SECRET-1\nkey = wJalr-SECRET-2\n",
    "env": "API_TOKEN=SECRET-3\n",
    "keys.yaml": "password: SECRET-4\ntoken: SECRET-5\n",
    "alias.yaml": "token: *SECRET-6\n",
    "tagged.yaml": "token: !SECRET-7 x\n",
}


@pytest.mark.parametrize("name", sorted(SECRETS))
def test_a_sweep_base_that_is_not_a_problem_file_is_named_not_quoted(tmp_path, name):
    (tmp_path / name).write_text(SECRETS[name], encoding="utf-8")
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(f"base: {name}\nvary:\n  task.t_final: [1.5]\n", encoding="utf-8")
    code, out, err = run(["check", str(sweep)])
    assert code == 2 and out == ""
    assert "SECRET" not in err and "password" not in err and "token" not in err.lower()
    base = tmp_path / name
    assert err in (
        f"error: base: {base} is not valid YAML (flexbvp check {base} shows where)\n",
        f"error: base: {base} is not a problem file (it sets none of robot, task, initial, ...)\n",
    )

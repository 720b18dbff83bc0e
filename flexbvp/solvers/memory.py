"""How much memory a collocation solve may use, and how much one Newton solve on a mesh needs.

``scipy.integrate.solve_bvp`` keeps its mesh fixed during each Newton solve and refines only
between them, checking ``max_nodes`` before it builds a larger mesh. The Newton solve on the
largest mesh is what fills the memory: the collocation Jacobian (``2 (m - 1)`` blocks of
``n x n``, built from the model's Jacobian at the nodes and midpoints and several temporaries
of the same size), its sparse LU factors (SuperLU's fill: several times the Jacobian's
non-zeros) and, while the next iteration factorises, the previous factors too. All of these
grow like ``n^2 m``, so :func:`newton_peak_bytes` predicts the peak as ``_BYTES_PER_ENTRY`` bytes
per entry ``n^2 m`` (plus the ``(n + k)`` unknown parameters' share), and :func:`largest_mesh`
turns a memory limit into the largest mesh whose Newton solve fits. The constant is measured
(``benchmarks/bench_memory.py``, results in ``benchmarks/results/memory.md``): the peak resident
memory of one ``solve_bvp`` solve above the process's resident memory before it, on the
three-link and the paper's arms at 500 to 16 000 nodes, and taken with a margin above the
largest ratio measured, so that the prediction errs towards refusing.

The limit (:func:`effective_limit`): the one asked for (``solver.memory_limit``), by default
:data:`DEFAULT_FRACTION` of the machine's memory, and never more than what the address-space
limit (``RLIMIT_AS``, ``ulimit -v``) leaves above the process's present size: past that every
allocation fails, whatever the machine has.
"""

from __future__ import annotations

import os
import resource

__all__ = [
    "DEFAULT_FRACTION",
    "address_space_headroom",
    "default_limit",
    "effective_limit",
    "format_bytes",
    "largest_mesh",
    "machine_memory",
    "newton_peak_bytes",
]

#: The default limit, as a fraction of the machine's memory (MemTotal): a solve may use half,
#: leaving the rest to the other processes of a busy machine (a forked second start included).
DEFAULT_FRACTION = 0.5

# Peak bytes of one Newton solve per entry n^2 m of the collocation Jacobian's blocks; measured
# (module docstring) and rounded up.
_BYTES_PER_ENTRY = 300
# What one Newton solve needs whatever its size (SciPy's and SuperLU's fixed workspaces).
_FIXED_BYTES = 32 * 2**20

def format_bytes(size: float) -> str:
    """``1.5e9`` -> ``"1.5 GB"`` (powers of 1000, as :func:`parse_size` reads them)."""
    for unit, factor in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if size >= factor:
            return f"{size / factor:.3g} {unit}"
    return f"{size:.0f} B"


def machine_memory() -> int | None:
    """The machine's memory in bytes (``MemTotal`` of ``/proc/meminfo``, else ``sysconf``);
    None when neither says."""
    try:
        with open("/proc/meminfo", encoding="ascii") as info:
            for line in info:
                if line.startswith("MemTotal:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (OSError, ValueError, AttributeError):
        return None


def _process_size() -> int | None:
    """The process's present address-space size (``VmSize``) in bytes, or None."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def address_space_headroom() -> int | None:
    """What ``RLIMIT_AS`` (``ulimit -v``) leaves above the process's present size, in bytes;
    None without such a limit (or where the present size cannot be read)."""
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    size = _process_size()
    if size is None:
        return None
    return max(0, int(soft) - size)


def default_limit() -> int | None:
    """:data:`DEFAULT_FRACTION` of :func:`machine_memory` (None when that is unknown)."""
    total = machine_memory()
    return None if total is None else int(DEFAULT_FRACTION * total)


def effective_limit(asked: int | None = None) -> int | None:
    """The bytes a solve may use now: ``asked`` (None: :func:`default_limit`), and at most
    :func:`address_space_headroom`. None: no limit is known."""
    limit = default_limit() if asked is None else int(asked)
    headroom = address_space_headroom()
    if headroom is not None:
        limit = headroom if limit is None else min(limit, headroom)
    return limit


def newton_peak_bytes(m: int, n: int, k: int = 0) -> int:
    """The predicted peak memory of one Newton solve of ``solve_bvp`` on ``m`` nodes, ``n``
    components and ``k`` unknown parameters, in bytes (module docstring)."""
    width = n + k
    return int(_FIXED_BYTES + _BYTES_PER_ENTRY * width * width * m)


def largest_mesh(limit: int, n: int, k: int = 0) -> int:
    """The most nodes whose Newton solve :func:`newton_peak_bytes` predicts within ``limit``
    bytes (0 when not even the fixed share fits)."""
    width = n + k
    room = limit - _FIXED_BYTES
    return max(0, int(room // (_BYTES_PER_ENTRY * width * width)))

"""How much memory a collocation solve may use, and how much one Newton solve on a mesh needs.

``scipy.integrate.solve_bvp`` keeps its mesh fixed during each Newton solve and refines only
between them, checking ``max_nodes`` before it builds a larger mesh. The Newton solve on the
largest mesh is what fills the memory: the model's Jacobian at the nodes and midpoints, the
collocation Jacobian's ``2 (m - 1)`` blocks of ``n x n`` and the temporaries that build them,
the sparse matrix and its LU factors (SuperLU's fill on these matrices is small: ``L`` and ``U``
hold about 1.2 times the Jacobian's non-zeros) and, while the next iteration factorises, the
previous factors too. All of it grows like ``n^2 m``, with a share per component and node (the
state, the residuals at three points per interval) that weighs only for small ``n``.
:func:`newton_peak_bytes` predicts the peak of resident memory that way.

The address space a solve reserves is much larger than what it touches: SuperLU first asks for
room for the factors by a fill estimate of its own (about twenty times the matrix's non-zeros,
shrunk only when the request is refused), so ``ulimit -v`` bounds the meshes about ten times
more tightly than the same amount of resident memory does. :func:`newton_address_space_bytes`
predicts that reservation; an address-space limit is held to it, because past it SuperLU's
next allocations fail.

Both constants are measured (``benchmarks/bench_memory.py calibrate``, results in
``benchmarks/results/memory.md``): the peak resident memory (``VmHWM``) and address space
(``VmPeak``) of one ``solve_bvp`` solve above the process's before it, on the three-link and
the paper's arms (28 and 16 components) and a two-component layer problem at 1000 to 12 000
nodes, and rounded up above the largest ratio measured, so that the prediction errs towards
refusing.

The limits (:func:`budget`): the one asked for (``solver.memory_limit``), by default
:data:`DEFAULT_FRACTION` of the machine's memory, on resident memory; and what the
address-space limit (``RLIMIT_AS``, ``ulimit -v``) leaves above the process's present size.
"""

from __future__ import annotations

import os
import resource
from dataclasses import dataclass

__all__ = [
    "DEFAULT_FRACTION",
    "MemoryBudget",
    "address_space_headroom",
    "budget",
    "default_limit",
    "format_bytes",
    "machine_memory",
    "newton_address_space_bytes",
    "newton_peak_bytes",
]

#: The default limit, as a fraction of the machine's memory (MemTotal). The prediction is
#: conservative (measured peaks are 60 to 85 % of it on the arms' large meshes), so three
#: quarters of the machine leaves room for the other processes of a busy machine.
DEFAULT_FRACTION = 0.75

# Peak bytes of one Newton solve: per entry n^2 m of the collocation Jacobian's blocks, per
# component and node, and whatever the size. Measured (module docstring): 200 to 310 bytes per
# entry at 1000 to 16 000 nodes, the larger ratios on the smaller meshes, where the arm model's
# fixed share (its generated code's temporaries) weighs more; about 190 bytes per value beyond
# the entries on the two-component problem. The fixed share covers the arms' intercept.
_RESIDENT_PER_ENTRY = 280
_RESIDENT_PER_VALUE = 200
_RESIDENT_FIXED = 128 * 2**20
# Address space, likewise: 3040 to 3240 bytes per entry measured (VmPeak), nothing more per
# node, an intercept of about 33 MB.
_ADDRESS_PER_ENTRY = 3600
_ADDRESS_PER_VALUE = 0
_ADDRESS_FIXED = 48 * 2**20
_RESIDENT = (_RESIDENT_PER_ENTRY, _RESIDENT_PER_VALUE, _RESIDENT_FIXED)
_ADDRESS = (_ADDRESS_PER_ENTRY, _ADDRESS_PER_VALUE, _ADDRESS_FIXED)


@dataclass(frozen=True)
class MemoryBudget:
    """What a solve may use: ``resident`` bytes of memory (the asked limit or the default)
    and ``address_space`` bytes of address space (what ``RLIMIT_AS`` leaves); None: no such
    limit."""

    resident: int | None
    address_space: int | None

    def largest_mesh(self, n: int, k: int = 0) -> int | None:
        """The most nodes whose Newton solve fits both limits (None: no limit; 0: none fits)."""
        fits = [
            _nodes_within(limit, n + k, *model)
            for limit, model in ((self.resident, _RESIDENT), (self.address_space, _ADDRESS))
            if limit is not None
        ]
        return min(fits) if fits else None

    def address_space_binds(self, n: int, k: int = 0) -> bool:
        """Whether the address-space limit, not the resident one, is the tighter here."""
        if self.address_space is None:
            return False
        resident = _nodes_within(self.resident, n + k, *_RESIDENT)
        return _nodes_within(self.address_space, n + k, *_ADDRESS) < resident

    def describe(self, n: int, k: int = 0) -> str:
        """The binding limit in words: ``"memory limit of 12.6 GB (solver.memory_limit)"``, or
        ``"memory limit of 2.1 GB of address space (what ulimit -v leaves)"``."""
        if self.address_space_binds(n, k):
            return (
                f"memory limit of {format_bytes(self.address_space)} of address space "
                "(what ulimit -v leaves)"
            )
        return f"memory limit of {format_bytes(self.resident)} (solver.memory_limit)"

    def predicted(self, m: int, n: int, k: int = 0) -> int:
        """What a Newton solve on ``m`` nodes needs of the binding limit's kind, in bytes."""
        if self.address_space_binds(n, k):
            return newton_address_space_bytes(m, n, k)
        return newton_peak_bytes(m, n, k)

    def remedy(self, n: int, k: int = 0) -> str:
        """What lifts the binding limit."""
        which = "ulimit -v" if self.address_space_binds(n, k) else "solver.memory_limit"
        return f"raise {which} or loosen tol"


def _nodes_within(limit: int | None, width: int, per_entry: int, per_value: int, fixed: int):
    """The most nodes of ``width`` components whose Newton solve the model predicts within
    ``limit`` bytes (a very large number for no limit)."""
    if limit is None:
        return 2**62
    per_node = per_entry * width * width + per_value * width
    return max(0, int((limit - fixed) // per_node))


def _predicted(m: int, width: int, per_entry: int, per_value: int, fixed: int) -> int:
    return int(fixed + (per_entry * width * width + per_value * width) * m)


def budget(asked: int | None = None) -> MemoryBudget:
    """The budget of a solve starting now: ``asked`` bytes (None: :func:`default_limit`) and
    what :func:`address_space_headroom` leaves."""
    resident = default_limit() if asked is None else int(asked)
    return MemoryBudget(resident, address_space_headroom())


def newton_peak_bytes(m: int, n: int, k: int = 0) -> int:
    """The predicted peak resident memory of one Newton solve of ``solve_bvp`` on ``m`` nodes,
    ``n`` components and ``k`` unknown parameters, in bytes (module docstring)."""
    return _predicted(m, n + k, *_RESIDENT)


def newton_address_space_bytes(m: int, n: int, k: int = 0) -> int:
    """The same solve's predicted peak of address space (what ``ulimit -v`` bounds)."""
    return _predicted(m, n + k, *_ADDRESS)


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

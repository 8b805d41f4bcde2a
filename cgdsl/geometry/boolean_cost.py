"""What a manifold3d operation will cost, checked before it is called.

manifold3d does not survive running out of memory: under an address-space limit
(RLIMIT_AS) an allocation failure inside it ended the process with SIGSEGV (a union of
2,000 spheres, a 1e9 mm shaft split into 6.4 million side triangles). Its memory grows
with the triangles it is given (0.35-0.65 KB per input triangle were measured for batch
union, see :data:`BYTES_PER_TRIANGLE`), so an operation is refused with a BudgetError
before the call when

- its operands hold more than :data:`MAX_BOOLEAN_TRIANGLES` triangles in all, or
- the estimate of its memory exceeds what is left: the address space under RLIMIT_AS
  minus what the process maps now, or the machine's available memory
  (``MemAvailable``), whichever is less.

Imports nothing from manifold3d or the evaluator (a pure estimate).
"""

from __future__ import annotations

import os
import resource
from collections.abc import Sequence

from cgdsl.errors import BudgetError

__all__ = ["check_cost", "memory_headroom", "MAX_BOOLEAN_TRIANGLES", "BYTES_PER_TRIANGLE"]

#: Most triangles (all operands, or the estimated result of an extrusion) one manifold3d
#: operation may take.
MAX_BOOLEAN_TRIANGLES = 2_000_000
#: Memory assumed per input triangle: 0.35-0.65 KB measured (unions of 200-600 spheres,
#: apart and heavily overlapping), taken about twice.
BYTES_PER_TRIANGLE = 1024
#: Fixed allowance for the call (thread stacks, allocator arenas).
BASE_BYTES = 256 << 20


def memory_headroom() -> int | None:
    """Bytes the process can still allocate (None when unknown: no limit, no /proc)."""
    room: list[int] = []
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        try:
            with open("/proc/self/statm") as f:
                mapped = int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
            room.append(soft - mapped)
        except (OSError, ValueError, IndexError):
            pass
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    room.append(int(line.split()[1]) * 1024)
                    break
    except (OSError, ValueError, IndexError):
        pass
    return min(room) if room else None


def check_cost(op: str, triangle_counts: Sequence[int]) -> None:
    """Refuse the operation ``op`` on operands of these triangle counts if it cannot fit.

    Raises:
        BudgetError: over :data:`MAX_BOOLEAN_TRIANGLES`, or not enough memory left.
    """
    total = int(sum(triangle_counts))
    if total > MAX_BOOLEAN_TRIANGLES:
        raise BudgetError(
            f"the {op} would handle {total:,} triangles in all, more than the "
            f"{MAX_BOOLEAN_TRIANGLES:,} one manifold3d operation may take; lower the "
            "resolution (fn, fa, fs, levels, tol) or combine fewer parts at once")
    need = BASE_BYTES + total * BYTES_PER_TRIANGLE
    room = memory_headroom()
    if room is not None and need > room:
        raise BudgetError(
            f"the {op} of {total:,} triangles needs about {need / 2**30:.1f} GiB, and only "
            f"{max(room, 0) / 2**30:.1f} GiB of memory are left; lower the resolution or "
            "combine fewer parts at once")

"""Array helpers shared by every kernel package.

Kernel values are immutable: arrays handed out are marked read-only. Imports only numpy.
"""

from __future__ import annotations

import numpy as np

__all__ = ["read_only"]


def read_only(a: np.ndarray) -> np.ndarray:
    """Mark ``a`` read-only in place and return it (kernel arrays are immutable values)."""
    a.setflags(write=False)
    return a

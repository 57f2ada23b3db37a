"""What fits in this machine's memory: the one budget every size check is held to.

A run's trajectory, a channel's packets in flight, an identification's runs, an
analysis's frequency grid and map: each is estimated before anything is
allocated and refused, with the estimate and what to change, above
``memory_budget()``.

Pure standard library.
"""

from __future__ import annotations

import os

__all__ = ["memory_budget"]


def memory_budget() -> int:
    """The most memory (bytes) one request may take: half of this machine's RAM."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return 8 << 30

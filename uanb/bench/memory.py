"""Process memory readings (Linux /proc, falling back to getrusage) in bytes."""

from __future__ import annotations

import resource
from pathlib import Path


def _status_field(field: str) -> int | None:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def current_rss() -> int:
    """Resident set size now."""
    value = _status_field("VmRSS")
    return value if value is not None else peak_rss()


def peak_rss() -> int:
    """Highest resident set size of this process so far."""
    value = _status_field("VmHWM")
    return value if value is not None else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024

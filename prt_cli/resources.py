"""What this machine can hold: available memory and free disk space, and sizes as text.

Large work (a glossy bake, a glossy render) estimates what it needs before it starts and
refuses up front, naming the size, rather than failing half-way with an out-of-memory kill or
a full disk. The estimates are the arrays the work allocates; the figures compared against are
the kernel's own (``MemAvailable`` of /proc/meminfo, and a cgroup memory limit when the
process runs under one) and ``shutil.disk_usage`` of the output's folder.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

#: Headroom kept free beyond an estimate: the interpreter, numpy's temporaries, the page cache
#: the OS needs to keep working.
MEMORY_HEADROOM = 256 * 2**20


def size_text(nbytes: float) -> str:
    """``1.23 GB``-style text (decimal units, as ``df -H`` and file managers show them)."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{int(nbytes)} bytes"


def _cgroup_limit() -> int | None:
    """The memory this process's cgroup may still take (v2 ``memory.max − memory.current``,
    or v1's limit), or None when there is no limit."""
    for limit, used in (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
                        ("/sys/fs/cgroup/memory/memory.limit_in_bytes",
                         "/sys/fs/cgroup/memory/memory.usage_in_bytes")):
        try:
            text = Path(limit).read_text().strip()
            if text == "max":
                return None
            cap = int(text)
            if cap >= 1 << 60:           # v1's "unlimited"
                return None
            return max(0, cap - int(Path(used).read_text().strip()))
        except (OSError, ValueError):
            continue
    return None


def available_memory() -> int | None:
    """Bytes of memory a new allocation can take without swapping, or None if unknown."""
    avail = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                avail = int(line.split()[1]) * 1024
                break
    except (OSError, ValueError, IndexError):
        avail = None
    if avail is None and hasattr(os, "sysconf"):
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError):
            avail = None
    cap = _cgroup_limit()
    if cap is not None:
        avail = cap if avail is None else min(avail, cap)
    return avail


def free_disk(path) -> int | None:
    """Free bytes on the file system of ``path``'s folder, or None if unknown."""
    folder = Path(path).parent if not Path(path).is_dir() else Path(path)
    try:
        return shutil.disk_usage(folder if str(folder) else ".").free
    except OSError:
        return None

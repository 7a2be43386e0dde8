"""Numba's disk cache of our kernels, dropped whole when any kernel's source changed.

Numba keys a kernel's cached machine code on its own source file only (modification time and
size). Our kernels inline functions from other files (every planner kernel inlines the broad
phase of `broad_phase.py`), so after a change to `broad_phase.py` alone an unchanged
`_edge_kernels.py` would keep running the old inlined copy: with the grid's layout changed, that
copy reads the new arrays wrongly (it let prisms through once). A checkout updated by `git pull`
keeps its `__pycache__`, so this happens to a user, not only to us.

`drop_stale_kernel_caches()` (run when `arrt_mav` is imported, before any kernel can load)
fingerprints the bytes of every kernel module and, when the fingerprint differs from the one the
cache was built under, removes the cached kernels of those modules so they are compiled afresh;
then it records the new fingerprint. Where the cache cannot be written (a read-only install),
nothing is done: such an install changes only by being reinstalled, which rewrites every file.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

PACKAGE_DIR = Path(os.path.abspath(__file__)).parent  # as numba sees the modules' files

#: The modules holding numba kernels (`@njit(cache=True)`), relative to the package.
KERNEL_MODULES = (
    "broad_phase.py",
    "fleet/closest_approach.py",
    "planners/_edge_kernels.py",
    "planners/_gap_kernels.py",
    "planners/_obstacle_kernels.py",
    "planners/_visibility_kernels.py",
    "planners/edge_geometry.py",
    "planners/tree_kernels.py",
)
STAMP_NAME = "arrt-mav-kernels.sha256"


def fingerprint(sources: list[Path]) -> str:
    """sha256 over the sources' names and bytes (a missing file counts as empty)."""
    digest = hashlib.sha256()
    for source in sources:
        digest.update(source.name.encode() + b"\0")
        digest.update(source.read_bytes() if source.is_file() else b"")
    return digest.hexdigest()


def cache_dir_of(source: Path, numba_cache_dir: str | None) -> Path:
    """Where numba keeps `source`'s kernels: `__pycache__` beside it, or with NUMBA_CACHE_DIR set,
    the folder numba names `<parent>_<sha1 of the source's folder>` in it (numba's writable locators,
    `numba.core.caching`)."""
    folder = os.path.dirname(os.path.abspath(source))
    if numba_cache_dir:
        hashed = hashlib.sha1(folder.encode()).hexdigest()
        return Path(numba_cache_dir) / f"{os.path.basename(folder)}_{hashed}"
    return Path(folder) / "__pycache__"


def drop_stale_kernel_caches(sources: list[Path] | None = None, numba_cache_dir: str | None = None) -> bool:
    """Remove the cached kernels of `sources` (default: ours) when their fingerprint changed; True if
    it removed any. The fingerprint is kept in the first source's cache folder."""
    sources = sources if sources is not None else [PACKAGE_DIR / m for m in KERNEL_MODULES]
    numba_cache_dir = numba_cache_dir if numba_cache_dir is not None else os.environ.get("NUMBA_CACHE_DIR")
    stamp = cache_dir_of(sources[0], numba_cache_dir) / STAMP_NAME
    current = fingerprint(sources)
    try:
        if stamp.read_text().strip() == current:
            return False
    except OSError:
        pass  # no fingerprint yet: an empty cache, or one built before fingerprints
    removed = False
    try:
        for source in sources:
            folder = cache_dir_of(source, numba_cache_dir)
            if not folder.is_dir():
                continue
            for cached in folder.glob(f"{source.stem}.*"):
                if cached.suffix in (".nbi", ".nbc"):
                    cached.unlink(missing_ok=True)
                    removed = True
        stamp.parent.mkdir(parents=True, exist_ok=True)
        temporary = stamp.with_name(f"{STAMP_NAME}.{os.getpid()}")
        temporary.write_text(current + "\n")
        temporary.replace(stamp)
    except OSError:  # a read-only install: its files change only by reinstalling
        return removed
    return removed

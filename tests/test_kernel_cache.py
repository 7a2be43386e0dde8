"""Numba's cache of our kernels is dropped whole when any kernel module changed (kernel_cache.py):
numba itself would keep a kernel whose inlined callee, in another file, changed."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from arrt_mav.kernel_cache import KERNEL_MODULES, PACKAGE_DIR, STAMP_NAME, cache_dir_of, drop_stale_kernel_caches


def _layout(root: Path) -> list[Path]:
    (root / "planners").mkdir(parents=True)
    sources = [root / "broad_phase.py", root / "planners" / "_edge_kernels.py"]
    for source in sources:
        source.write_text(f"# {source.name}\n")
    return sources


def _cached(source: Path, numba_cache_dir: str | None) -> list[Path]:
    folder = cache_dir_of(source, numba_cache_dir)
    folder.mkdir(parents=True, exist_ok=True)
    files = [folder / f"{source.stem}.seg_free-291.py311.nbi", folder / f"{source.stem}.seg_free-291.py311.1.nbc"]
    for f in files:
        f.write_bytes(b"cached")
    return files


def test_a_change_to_one_kernel_module_drops_every_cached_kernel(tmp_path):
    sources = _layout(tmp_path / "pkg")
    assert drop_stale_kernel_caches(sources, "") is False  # nothing cached yet: the fingerprint is recorded
    cached = [f for s in sources for f in _cached(s, "")]
    other = cache_dir_of(sources[1], "") / "refine.cpython-311.pyc"  # not a kernel cache: kept
    other.write_bytes(b"pyc")
    assert drop_stale_kernel_caches(sources, "") is False and all(f.exists() for f in cached)  # unchanged
    sources[0].write_text("# broad_phase.py, its grid changed\n")  # the callee alone changes
    assert drop_stale_kernel_caches(sources, "") is True
    assert not any(f.exists() for f in cached) and other.exists()  # the unchanged module's kernels too
    assert drop_stale_kernel_caches(sources, "") is False  # the new fingerprint is kept


def test_numba_cache_dir_is_searched_where_numba_writes(tmp_path):
    from numba.core.caching import _CacheLocator

    sources = _layout(tmp_path / "pkg")
    cache = str(tmp_path / "numba-cache")
    for source in sources:
        expected = Path(cache) / _CacheLocator.get_suitable_cache_subpath(str(source))
        assert cache_dir_of(source, cache) == expected
    drop_stale_kernel_caches(sources, cache)
    cached = _cached(sources[1], cache)
    sources[1].write_text("# changed\n")
    assert drop_stale_kernel_caches(sources, cache) is True and not any(f.exists() for f in cached)
    assert (cache_dir_of(sources[0], cache) / STAMP_NAME).read_text().strip() == hashlib.sha256(
        b"broad_phase.py\0# broad_phase.py\n_edge_kernels.py\0# changed\n").hexdigest()


def test_a_read_only_cache_is_left_alone(tmp_path):
    sources = _layout(tmp_path / "pkg")
    folder = cache_dir_of(sources[0], "")
    folder.mkdir()
    os.chmod(folder, 0o500)
    try:
        if os.access(folder, os.W_OK):  # root ignores the mode: nothing to show here
            return
        assert drop_stale_kernel_caches(sources, "") is False
    finally:
        os.chmod(folder, 0o700)


def test_every_module_with_a_cached_kernel_is_fingerprinted():
    with_kernels = sorted(str(p.relative_to(PACKAGE_DIR)) for p in PACKAGE_DIR.rglob("*.py")
                          if "cache=True" in p.read_text() and p.name != "kernel_cache.py")
    assert with_kernels == sorted(KERNEL_MODULES)

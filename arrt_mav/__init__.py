"""arrt-mav: a MAVLink companion-computer mission planner built on Adapted-RRT."""

from arrt_mav.kernel_cache import drop_stale_kernel_caches

__version__ = "0.1.0"

drop_stale_kernel_caches()  # before any kernel loads from numba's cache (kernel_cache.py says why)

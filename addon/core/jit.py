"""The compiled kernels' setup: numba's on-disk cache and the one cap on threads.

Umbra's hot loops (the rasterizer) are compiled by numba on first use and cached on
disk, so a user pays the compile once (about a second or two), not every session.  The
cache goes beside the sources when that folder is writable (``__pycache__``); for an
extension installed read-only, ``NUMBA_CACHE_DIR`` is pointed at a per-user folder
before numba is imported, unless the user has set it.

Threads: every parallel kernel uses :func:`thread_count` threads, which is the
``UMBRA_THREADS`` environment variable when set (a positive integer), else what
:func:`use_threads` was given (the add-on's Threads setting), else all cores.  Results do
not depend on it: work splits by image band, and each pixel is written by one band only.
"""
import os
import tempfile

_HERE = os.path.dirname(os.path.abspath(__file__))


def _cache_dir():
    """Where numba's cache goes when the sources' folder is read-only."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    for root in (base, tempfile.gettempdir()):
        path = os.path.join(root, "umbra", "numba")
        try:
            os.makedirs(path, exist_ok=True)
        except OSError:
            continue
        if os.access(path, os.W_OK):
            return path
    return None


if "NUMBA_CACHE_DIR" not in os.environ and not os.access(_HERE, os.W_OK):
    _dir = _cache_dir()
    if _dir:
        os.environ["NUMBA_CACHE_DIR"] = _dir

import numba  # noqa: E402  (after the cache folder is settled: numba reads it on import)

#: Decorator of Umbra's kernels: cached on disk, IEEE division (x / 0 gives inf or nan as in
#: numpy, never an exception), no fast-math, so results match numpy's bit for bit.
kernel = numba.njit(cache=True, nogil=True, error_model="numpy")
#: The same, for the small helpers of hot loops: inlined into each caller (numba's own
#: inlining, before LLVM), so a call in an inner loop passes no arrays and counts no
#: references.
inline_kernel = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
#: The same, for kernels with a ``prange`` loop.
parallel_kernel = numba.njit(cache=True, nogil=True, error_model="numpy", parallel=True)
prange = numba.prange

_chosen = 0


def use_threads(count):
    """Cap the kernels' threads at ``count`` (0: all cores); ``UMBRA_THREADS`` overrides it."""
    global _chosen
    _chosen = max(int(count), 0)


def thread_count():
    """Threads the next parallel kernel gets: ``UMBRA_THREADS``, else :func:`use_threads`'s
    count, else all cores; at least 1 and at most the cores numba started with."""
    most = numba.config.NUMBA_NUM_THREADS
    env = os.environ.get("UMBRA_THREADS", "").strip()
    count = int(env) if env.isdigit() and int(env) > 0 else (_chosen or most)
    return max(1, min(count, most))


def set_threads():
    """Apply :func:`thread_count` to numba before a parallel call; returns the count."""
    count = thread_count()
    numba.set_num_threads(count)
    return count

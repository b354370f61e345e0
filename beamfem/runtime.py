"""Process-wide runtime tuning for beamfem's solvers, applied only when asked: ``configure()``.

``import beamfem`` changes nothing in the host process.  The ``netforce`` CLI calls ``configure()``
before any command runs, and the campaign's joblib workers call it at the top of each task;
a library user opts in the same way (docs/runtime.md)::

    from beamfem import runtime
    runtime.configure()          # before numpy is imported, for the thread settings to take effect

Threads (``threads=True``).  MKL's OpenMP threads spin for ``KMP_BLOCKTIME`` (200 ms by default)
after each parallel region, and OpenBLAS starts its threads for every vector dot above a size; on
a machine with few cores those spinning threads take the cores numba's parallel kernels run on
next.  ``configure`` sets ``KMP_BLOCKTIME=0`` and ``OPENBLAS_NUM_THREADS=1``.  They take effect
only if set before the runtime loads: OpenBLAS at the first ``import numpy``, MKL at the first
PARDISO solver.

Memory (``malloc=True``).  glibc serves large blocks by ``mmap`` and unmaps them on ``free``, so
every tangent evaluation page-faults its fresh element blocks and CSR values in again.  With
``mallopt(M_MMAP_MAX, 0)`` and ``M_TRIM_THRESHOLD`` at its maximum, freed blocks stay in the heap
and are reused.  The price is a heap that does not shrink: the process keeps its peak memory until
it exits.  Measurements: docs/benchmarks.md, section 7.

Compilation (``share_compilation=True``).  A kernel declared with ``cache=True`` is compiled
under a file lock beside its cache entry (``beamfem._compile_lock``), so that processes starting
together on a cold cache (a campaign's workers, pytest-xdist's) compile each kernel once and the
others load it, instead of all compiling the same kernels at the same time.

Every setting yields to the environment: ``KMP_BLOCKTIME`` / ``OPENBLAS_NUM_THREADS`` if already
set, and the malloc settings are left alone if ``MALLOC_MMAP_MAX_`` or ``MALLOC_TRIM_THRESHOLD_``
(glibc's own variables) is set, or where glibc is absent.
"""
import ctypes
import os

from beamfem import _compile_lock

THREAD_DEFAULTS = {"KMP_BLOCKTIME": "0", "OPENBLAS_NUM_THREADS": "1"}
_M_TRIM_THRESHOLD, _M_MMAP_MAX = -1, -4  # glibc's mallopt parameters (malloc.h)
_malloc_done = False


def configure(*, threads=True, malloc=True, share_compilation=True):
    """Apply the runtime settings to this process; returns what was applied.

    ``threads``: set the ``THREAD_DEFAULTS`` environment variables that are not set yet.
    ``malloc``: keep freed large blocks in glibc's heap (once per process).
    ``share_compilation``: compile each cached kernel under its file lock (once per process).
    Returns ``{"env": {name: value set}, "malloc": bool, "share_compilation": bool}`` (``malloc``
    True if mallopt was called by this or an earlier call).
    """
    env = {}
    if threads:
        for key, value in THREAD_DEFAULTS.items():
            if key not in os.environ:
                os.environ[key] = env[key] = value
    shared = _compile_lock.install() if share_compilation else _compile_lock.installed()
    return {"env": env, "malloc": _keep_heap() if malloc else _malloc_done, "share_compilation": shared}


def _keep_heap():
    global _malloc_done
    if _malloc_done:
        return True
    if "MALLOC_MMAP_MAX_" in os.environ or "MALLOC_TRIM_THRESHOLD_" in os.environ:
        return False
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(_M_MMAP_MAX, 0)
        libc.mallopt(_M_TRIM_THRESHOLD, 2 ** 31 - 1)
    except (OSError, AttributeError):  # not glibc: nothing to tune
        return False
    _malloc_done = True
    return True

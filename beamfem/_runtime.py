"""Process-wide runtime defaults, set once on ``import beamfem``: thread runtimes and glibc's malloc.

Threads.  After each parallel region MKL's OpenMP threads spin for ``KMP_BLOCKTIME`` = 200 ms,
and OpenBLAS starts threads for every vector dot above a size (``np.linalg.norm`` of a residual);
on a 2-core machine those spinning threads take the core that numba's parallel kernels run on
next.  Late in a paper-scale assembly (6 steps, 2 threads, ``bench_assemble_late.py``) the linker
tangents took 11.5 ms per evaluation with the defaults and 6.6 ms with ``KMP_BLOCKTIME=0`` and
``OPENBLAS_NUM_THREADS=1``; the wall time per step fell to 0.91x, the CPU time to 0.78x, the
factorization time was unchanged.  They take effect only if set before the runtime loads (MKL:
the first PARDISO solver; OpenBLAS: the first ``import numpy``), hence ``apply`` here and in the
console script's package (``cli/__init__.py``, which imports beamfem first).

Memory.  glibc serves large blocks by ``mmap`` and unmaps them on ``free``, so every tangent
evaluation at paper scale page-faults its ~85 MB of fresh element blocks and CSR values in again
(41 MB of linker blocks alone).  With ``mallopt(M_MMAP_MAX, 0)`` and ``M_TRIM_THRESHOLD`` at its
maximum, freed blocks stay in the heap and are reused: one paper-scale tangent evaluation (r000's
network, 2 threads) 40.5 -> 29.4 ms, the linker blocks 17.8 -> 8.0 ms; six late steps of the
paper-scale assembly 20.1 / 21.2 -> 19.4 / 19.9 s (two alternating pairs).  The price is a heap
that does not shrink: the process keeps its peak memory (2.1 -> 2.3 GB for an assembly) until it
exits.  All in docs/benchmarks.md section 4.

Every default yields to the environment: ``KMP_BLOCKTIME`` / ``OPENBLAS_NUM_THREADS`` if set, and
the malloc settings are left alone if ``MALLOC_MMAP_MAX_`` or ``MALLOC_TRIM_THRESHOLD_`` (glibc's own
variables) is set, or where glibc is absent.
"""
import ctypes
import os

THREAD_DEFAULTS = {"KMP_BLOCKTIME": "0", "OPENBLAS_NUM_THREADS": "1"}
_M_TRIM_THRESHOLD, _M_MMAP_MAX = -1, -4  # glibc's mallopt parameters (malloc.h)
_applied = False


def apply():
    """Set the defaults (once per process)."""
    global _applied
    if _applied:
        return
    _applied = True
    for key, value in THREAD_DEFAULTS.items():
        os.environ.setdefault(key, value)
    if "MALLOC_MMAP_MAX_" in os.environ or "MALLOC_TRIM_THRESHOLD_" in os.environ:
        return
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(_M_MMAP_MAX, 0)
        libc.mallopt(_M_TRIM_THRESHOLD, 2 ** 31 - 1)
    except (OSError, AttributeError):  # not glibc: nothing to tune
        pass

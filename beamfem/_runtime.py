"""Process-wide runtime defaults, set once on ``import beamfem``: the thread runtimes.

After each parallel region MKL's OpenMP threads spin for ``KMP_BLOCKTIME`` = 200 ms, and OpenBLAS
starts threads for every vector dot above a size (``np.linalg.norm`` of a residual); on a 2-core
machine those spinning threads take the core that numba's parallel kernels run on next.  Late in
a paper-scale assembly (6 steps, 2 threads, ``bench_assemble_late.py``) the linker tangents took
11.5 ms per evaluation with the defaults and 6.6 ms with ``KMP_BLOCKTIME=0`` and
``OPENBLAS_NUM_THREADS=1``; the wall time per step fell to 0.91x, the CPU time to 0.78x, the
factorization time was unchanged (docs/benchmarks.md section 4).  They take effect only if set
before the runtime loads (MKL: the first PARDISO solver; OpenBLAS: the first ``import numpy``),
hence ``apply`` here and in the console script's package (``cli/__init__.py``, which imports
beamfem first).  A value already in the environment wins.

(Measured and not kept: glibc's malloc without ``mmap`` for large blocks and without trimming,
so that the ~85 MB of fresh element blocks and CSR values of each paper-scale tangent are not
page-faulted in again: 40.5 -> 29.4 ms per tangent evaluation in isolation, but no change in a
whole assembly's profile, and a heap that never shrinks.)
"""
import os

THREAD_DEFAULTS = {"KMP_BLOCKTIME": "0", "OPENBLAS_NUM_THREADS": "1"}


def apply():
    """Set the defaults that the environment does not set already."""
    for key, value in THREAD_DEFAULTS.items():
        os.environ.setdefault(key, value)

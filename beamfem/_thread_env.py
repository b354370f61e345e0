"""Defaults for the thread runtimes that share the cores: MKL's (PARDISO), numba's (TBB), OpenBLAS's.

After each parallel region MKL's OpenMP threads spin for ``KMP_BLOCKTIME`` = 200 ms, and OpenBLAS
starts threads for every vector dot above a size (``np.linalg.norm`` of a residual); on a 2-core
machine those spinning threads take the core that numba's parallel kernels run on next.  Late in
a paper-scale assembly (6 steps, 2 threads, ``bench_assemble_late.py``) the linker tangents took
11.5 ms per evaluation with the defaults and 6.6 ms with ``KMP_BLOCKTIME=0`` and
``OPENBLAS_NUM_THREADS=1``; the wall time per step fell to 0.91x, the CPU time to 0.78x, the
factorization time was unchanged (docs/benchmarks.md section 4).  Both are only defaults: a value
already in the environment wins.  They take effect only if set before the runtime loads (MKL: the
first PARDISO solver; OpenBLAS: the first ``import numpy``), hence ``apply`` in
``beamfem/__init__.py`` and in the console script's package (``cli/__init__.py``).
"""
import os

DEFAULTS = {"KMP_BLOCKTIME": "0", "OPENBLAS_NUM_THREADS": "1"}


def apply():
    """Set the defaults that the environment does not set already."""
    for key, value in DEFAULTS.items():
        os.environ.setdefault(key, value)

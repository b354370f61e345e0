"""The CSR bookkeeping of one Newton iteration at paper scale, serial against threaded, side by side.

    python benchmarks/bench_csr_kernels.py [runs/paper/r000/assembled.h5] [--repeats 31]

On the tangent of an assembled network (realization 0 of ``configs/paper.yaml`` after 1.5 s: ~2900
crosslinks, n = 47 538, nnz 3.4 M) times, interleaved, medians in ms:

* ``Assembler.matrix``: the block scatter on one thread (``_scatter_add``, every group) against the
  row-partitioned threaded scatter (``_scatter_rows`` for the large groups);
* ``max_abs_row_sum`` (the backward-error scale), serial loop against the threaded one;
* ``A x - b`` (the refinement residual): scipy's ``A @ x - b`` against the threaded
  ``_sparse_kernels.residual`` that the solvers use.

Every threaded variant is checked equal to its serial twin bit for bit.
"""
from beamfem import runtime  # first: the runtime settings precede numpy's import
runtime.configure()

import argparse
import sys
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _late_network import DEFAULT, load_problem  # noqa: E402


@njit(cache=True)
def _row_sum_serial(indptr, data):
    best = 0.0
    for i in range(indptr.size - 1):
        s = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            s += abs(data[k])
        if s > best:
            best = s
    return best


def _median_ms(f, repeats):
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint", nargs="?", default=str(DEFAULT))
    ap.add_argument("--repeats", type=int, default=31)
    args = ap.parse_args(argv)
    net, bp = load_problem(args.checkpoint)
    from beamfem import _sparse_kernels as sk
    from beamfem import assembly as am
    prev = bp.model.state()
    _, kt = bp.model.evaluate(True)
    _, db = bp.drag.evaluate(prev, 0.01, True)
    _, xb = net.crosslinks.evaluate(True)
    blocks = [kt] + db + xb
    A = bp.assembler
    threads = numba.get_num_threads()

    def serial_matrix():
        data = np.zeros(A.nnz)
        for p, b in zip(A.positions, blocks):
            if p.size:
                am._scatter_add(data, p, am._flat(b))
        return data

    K = A.matrix(blocks)
    x = np.random.default_rng(0).standard_normal(A.ndof)
    rhs = np.random.default_rng(1).standard_normal(A.ndof)
    checks = {
        "matrix": np.array_equal(serial_matrix(), K.data),
        "row sum": _row_sum_serial(K.indptr, K.data) == sk.max_abs_row_sum(K.indptr, K.data),
        "A x - b": np.array_equal(K @ x - rhs, sk.residual(K.indptr, K.indices, K.data, x, rhs)[0]),
    }
    pairs = {"matrix": (serial_matrix, lambda: A.matrix(blocks)),
             "row sum": (lambda: _row_sum_serial(K.indptr, K.data), lambda: sk.max_abs_row_sum(K.indptr, K.data)),
             "A x - b": (lambda: K @ x - rhs, lambda: sk.residual(K.indptr, K.indices, K.data, x, rhs))}
    for a, b in pairs.values():  # compile and warm
        a(), b()
    times = {k: ([], []) for k in pairs}
    for _ in range(args.repeats):  # interleaved: the machine's drift hits both alike
        for k, (a, b) in pairs.items():
            times[k][0].append(_median_ms(a, 1))
            times[k][1].append(_median_ms(b, 1))
    print(f"\n{args.checkpoint}: n = {A.ndof}, nnz = {A.nnz}, {net.crosslinks.n} crosslinks, "
          f"{threads} threads, {args.repeats} interleaved repeats (medians)\n")
    print("| part | serial ms | threaded ms | ratio | equal bit for bit |")
    print("|---|---|---|---|---|")
    for k, (a, b) in times.items():
        ma, mb = float(np.median(a)), float(np.median(b))
        print(f"| {k} | {ma:.2f} | {mb:.2f} | {mb / ma:.2f} | {'yes' if checks[k] else 'NO'} |")


if __name__ == "__main__":
    main()

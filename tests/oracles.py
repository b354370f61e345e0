"""Reference implementations the tests (and a few benchmarks) compare the library against.

Each oracle computes what a library routine computes, by a different and simpler method, and is
used only to check it: none runs in the pipeline.

* ``TreeSearch``: the binding search's candidate pairs by scipy's periodic k-d tree, the same
  interface as ``pipelines.network.linkers._CellGrid`` (the periodic cell list it checks).
"""
import numpy as np
from scipy.spatial import cKDTree


class TreeSearch:
    """Candidate (centre, spot) pairs within ``r_out`` (padded) on a periodic k-d tree; the shell
    test itself is the caller's (``linkers._shell_pairs`` refilters and sorts)."""

    def __init__(self, W, box, r_max):
        self.tree = cKDTree(W, boxsize=box)

    def candidates(self, centres, r_in, r_out):
        lists = self.tree.query_ball_point(centres, r_out * (1 + 1e-9) + 1e-12, return_sorted=False)
        lens = np.fromiter((len(x) for x in lists), dtype=np.int64, count=len(lists))
        q = np.repeat(np.arange(len(lists), dtype=np.int64), lens)
        j = np.fromiter((i for x in lists for i in x), dtype=np.int64, count=int(lens.sum()))
        return q, j

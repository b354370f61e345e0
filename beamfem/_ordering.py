"""Fill-reducing ordering of a sparse pattern: METIS 5 nested dissection of its compressed graph.

A beam DOF never comes alone: the 9 DOFs of an end node (r, t, theta) and the 3 of a middle node
have the same rows, and a crosslink joins two elements' DOF sets whole.  The pattern's
*supervariables* (DOFs with identical rows) are found by a hash of each row's columns
(verified member by member), and the graph between them (vertex weight = its DOF count) is
ordered by METIS's multilevel nested dissection (``pymetis.nested_dissection``, ``nseps`` = 3
separators tried per level); each supervariable's DOFs then stay together, in increasing order.

A late paper-scale assembly tangent (n = 47 538) compresses to ~7860 supervariables with 70 k
graph entries; its factorization with this order against PARDISO's own METIS on the DOF graph:
``benchmarks/bench_ordering.py``, docs/benchmarks.md section 3.

Deterministic: the same pattern always gives the same order (fixed METIS seed), so a run
resumed from a checkpoint repeats an uninterrupted one.
"""
import numpy as np
from numba import njit

NSEPS = 3  # separators METIS tries per bisection, keeping the smallest (its nseps option)
# METIS's random seed: any fixed value makes the order reproducible; this one is kept because
# the order, and so every factorization's round-off, depends on it
SEED = 20261218


@njit(cache=True)
def _row_hashes(indptr, indices, weights):
    """A 64-bit hash per row: the row length and the sum of random weights of its columns."""
    n = indptr.size - 1
    h = np.empty(n, np.uint64)
    for i in range(n):
        s = np.uint64(indptr[i + 1] - indptr[i]) * np.uint64(0x9E3779B97F4A7C15)
        for k in range(indptr[i], indptr[i + 1]):
            s += weights[indices[k]]
        h[i] = s
    return h


@njit(cache=True)
def _same_row(indptr, indices, a, b):
    la, lb = indptr[a + 1] - indptr[a], indptr[b + 1] - indptr[b]
    if la != lb:
        return False
    for k in range(la):
        if indices[indptr[a] + k] != indices[indptr[b] + k]:
            return False
    return True


@njit(cache=True)
def _groups(indptr, indices, order, h):
    """Group id per row (rows in hash order ``order``): rows with equal hash *and* equal columns
    share an id; ids numbered by their smallest row.  Returns (gid, n_groups)."""
    n = order.size
    raw = np.full(n, -1, np.int64)
    first = np.empty(n, np.int64)  # the first row of each raw group
    ng = 0
    i = 0
    while i < n:
        j = i
        while j < n and h[order[j]] == h[order[i]]:
            j += 1
        for a in range(i, j):  # rows of one hash: each joins the first earlier row with its pattern
            r = order[a]
            if raw[r] >= 0:
                continue
            raw[r] = ng
            first[ng] = r
            for b in range(a + 1, j):
                q = order[b]
                if raw[q] < 0 and _same_row(indptr, indices, r, q):
                    raw[q] = ng
            ng += 1
        i = j
    # renumber by the smallest member row (deterministic, keeps the DOF numbering's locality)
    low = np.full(ng, n, np.int64)
    for r in range(n):
        if r < low[raw[r]]:
            low[raw[r]] = r
    rank = np.empty(ng, np.int64)
    by_low = np.argsort(low)
    for k in range(ng):
        rank[by_low[k]] = k
    gid = np.empty(n, np.int64)
    for r in range(n):
        gid[r] = rank[raw[r]]
    return gid, ng


@njit(cache=True)
def _compressed_graph(indptr, indices, gid, ng):
    """CSR adjacency (xadj, adjncy) between groups (no self loops, columns unsorted) and the
    groups' sizes, from one member row per group."""
    n = indptr.size - 1
    rep = np.full(ng, -1, np.int64)
    size = np.zeros(ng, np.int64)
    for r in range(n):
        size[gid[r]] += 1
        if rep[gid[r]] < 0:
            rep[gid[r]] = r
    mark = np.full(ng, -1, np.int64)
    xadj = np.zeros(ng + 1, np.int64)
    for g in range(ng):
        r = rep[g]
        c = 0
        for k in range(indptr[r], indptr[r + 1]):
            o = gid[indices[k]]
            if o != g and mark[o] != g:
                mark[o] = g
                c += 1
        xadj[g + 1] = xadj[g] + c
    adj = np.empty(xadj[ng], np.int64)
    mark[:] = -1
    for g in range(ng):
        r = rep[g]
        p = xadj[g]
        for k in range(indptr[r], indptr[r + 1]):
            o = gid[indices[k]]
            if o != g and mark[o] != g:
                mark[o] = g
                adj[p] = o
                p += 1
    return xadj, adj, size


def supervariables(indptr, indices):
    """(gid (n,), n_groups): rows of a CSR pattern with identical (sorted) columns share a group."""
    n = indptr.size - 1
    weights = np.random.default_rng(SEED).integers(1, 2 ** 63 - 1, max(n, 1), dtype=np.int64).astype(np.uint64)
    h = _row_hashes(indptr, indices, weights)
    order = np.argsort(h, kind="stable")
    return _groups(indptr, indices, order, h)


def nested_dissection(indptr, indices):
    """A fill-reducing order of a structurally symmetric CSR pattern with sorted columns:
    ``order[k]`` = the row placed k-th (PARDISO's ``perm`` with ``iparm(5)`` = 1), int32.
    None if pymetis is not installed or the graph is trivial (the caller keeps its own ordering)."""
    try:
        import pymetis
    except ImportError:
        return None
    n = indptr.size - 1
    if n < 2:
        return None
    indptr = np.ascontiguousarray(indptr)  # int32 or int64 as given: no 27 MB copy per pattern
    indices = np.ascontiguousarray(indices)
    gid, ng = supervariables(indptr, indices)
    xadj, adj, size = _compressed_graph(indptr, indices, gid, ng)
    if ng < 2 or adj.size == 0:
        return None
    import scipy.sparse as sp
    G = sp.csr_matrix((np.ones(adj.size, np.int8), adj, xadj), shape=(ng, ng))
    G = (G + G.T).tocsr()  # METIS needs a symmetric graph (it is, for an Assembler's pattern)
    G.sort_indices()
    perm, _ = pymetis.nested_dissection(
        adjacency=pymetis.CSRAdjacency(G.indptr.astype(np.int32), G.indices.astype(np.int32)),
        vweights=size.astype(np.int32), options=pymetis.Options(nseps=NSEPS, seed=SEED % (2 ** 31)))
    place = np.empty(ng, np.int64)
    place[np.asarray(perm, np.int64)] = np.arange(ng)
    return np.lexsort((np.arange(n), place[gid])).astype(np.int32)

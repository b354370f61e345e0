"""The compressed-graph nested dissection (``beamfem._ordering``) and its use by PARDISO."""
import numpy as np
import pytest
import scipy.sparse as sp

from beamfem import _ordering as od
from beamfem import linsolve as L
from beamfem.linsolve import pardiso
from beamfem.assembly import Assembler


def _beam_pattern(n_fil=30, seed=0):
    """An Assembler pattern like the network's: chains of 21-DOF elements sharing 9-DOF end nodes,
    3-DOF middle nodes, and 42-DOF crosslinks between random element pairs."""
    rng = np.random.default_rng(seed)
    maps, ndof, elems = [], 0, []
    for _ in range(n_fil):
        ends = [ndof + 9 * k + np.arange(9) for k in range(5)]
        ndof += 45
        for k in range(4):
            mid = ndof + np.arange(3)
            ndof += 3
            elems.append(np.concatenate([ends[k], ends[k + 1], mid]))
    elems = np.array(elems)
    pairs = rng.choice(len(elems), (40, 2))
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    links = np.concatenate([elems[pairs[:, 0]], elems[pairs[:, 1]]], axis=1)
    return Assembler(ndof, [elems, links]), elems


def test_supervariables_are_the_nodes():
    """Without crosslinks every interior end node (9 DOFs) and middle node (3 DOFs) is one group;
    a filament's first (last) end node has the rows of its element's middle node: one group of 12."""
    a, elems = _beam_pattern(n_fil=5)
    bare = Assembler(a.ndof, [elems])
    gid, ng = od.supervariables(bare.indptr, bare.indices)
    assert ng == 5 * 7
    sizes = np.bincount(gid)
    assert sorted(np.bincount(sizes)[[3, 9, 12]]) == [10, 10, 15]  # per filament: 2 x 3, 3 x 9, 2 x 12
    for g in range(ng):  # members of a group have identical rows
        rows = np.nonzero(gid == g)[0]
        ref = bare.indices[bare.indptr[rows[0]]:bare.indptr[rows[0] + 1]]
        for r in rows[1:]:
            np.testing.assert_array_equal(bare.indices[bare.indptr[r]:bare.indptr[r + 1]], ref)


def test_hash_collisions_do_not_merge_different_rows(monkeypatch):
    """A hash that collides for every row: the groups are still exactly the identical rows."""
    a, _ = _beam_pattern(n_fil=4)
    ref, nref = od.supervariables(a.indptr, a.indices)
    monkeypatch.setattr(od, "_row_hashes", lambda indptr, indices, w: np.zeros(indptr.size - 1, np.uint64))
    gid, ng = od.supervariables(a.indptr, a.indices)
    assert ng == nref
    np.testing.assert_array_equal(gid, ref)  # numbered by smallest member: the same ids


def test_order_is_a_deterministic_permutation_keeping_groups_together():
    a, _ = _beam_pattern()
    order = od.nested_dissection(a.indptr, a.indices)
    assert order.dtype == np.int32 and np.array_equal(np.sort(order), np.arange(a.ndof))
    np.testing.assert_array_equal(order, od.nested_dissection(a.indptr.copy(), a.indices.copy()))
    gid, _ = od.supervariables(a.indptr, a.indices)
    g = gid[order]
    assert np.count_nonzero(np.diff(g)) == len(np.unique(g)) - 1  # each group in one run


def test_order_reduces_fill_against_the_natural_one():
    """Symbolic Cholesky fill (scipy's SuperLU with the given order, no further permutation)."""
    a, _ = _beam_pattern(n_fil=60, seed=1)
    rng = np.random.default_rng(2)
    A = sp.csr_matrix((rng.uniform(-1, 1, a.nnz), a.indices, a.indptr), shape=(a.ndof, a.ndof))
    A = (A @ A.T + a.ndof * sp.eye(a.ndof)).tocsc()  # SPD with a (denser) related pattern

    def fill(perm):
        P = A[perm][:, perm].tocsc()
        lu = sp.linalg.splu(P, permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        return lu.L.nnz
    B = sp.csr_matrix(A)
    B.sort_indices()
    assert fill(od.nested_dissection(B.indptr, B.indices)) < 0.7 * fill(np.arange(a.ndof))


@pytest.mark.skipif("pardiso_chol" not in L.available_backends(), reason="PARDISO not installed")
def test_pardiso_with_the_compressed_graph_ordering_solves_to_the_check(monkeypatch):
    monkeypatch.setattr(pardiso, "_ORDER_CACHE", [None])
    a, _ = _beam_pattern(n_fil=40, seed=3)
    rng = np.random.default_rng(4)
    blocks = [rng.normal(size=(d.shape[0], d.shape[1], d.shape[1])) for d in a.dofmaps]
    blocks = [np.einsum("eij,ekj->eik", b, b) for b in blocks]  # SPD blocks
    A = a.matrix(blocks) + sp.eye(a.ndof, format="csr")
    A.sort_indices()
    b = rng.standard_normal(a.ndof)
    s = L.make_solver("auto", symmetric="refine", single=True, check_tol=1e-10)
    s.factorize(A)
    x = s.solve(b)
    assert s.name.startswith("pardiso")
    assert np.abs(A @ x - b).max() <= 1e-10 * (abs(A).sum(axis=1).max() * np.abs(x).max() + np.abs(b).max())

"""Every kernel with a parallel loop gives the serial loop's results bit for bit (each element or
node is computed alone, so splitting the loop over threads must not change a digit); the public
wrappers pick the parallel loop from 256 elements or nodes on, with more than one numba thread."""
import numpy as np

from beamfem import _drag_kernels as dk
from beamfem.elements import _hsr_kernels as hk
from oracles import reference_strains

NE = 300  # above both PARALLEL_MIN thresholds


def _state(seed=0, ne=NE):
    rng = np.random.default_rng(seed)
    nn = 2 * ne + 1  # end nodes 0..ne, middle nodes ne+1..2ne
    r = rng.normal(size=(nn, 3))
    t = rng.normal(size=(nn, 3))
    q = rng.normal(size=(nn, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    nodes = np.stack([np.arange(ne), np.arange(1, ne + 1), np.arange(ne + 1, 2 * ne + 1)], axis=1).astype(np.int64)
    l = rng.uniform(0.5, 1.5, ne)
    return rng, r, t, q, nodes, l


def test_translational_drag_parallel_equals_serial():
    rng, r, t, _, nodes, l = _state(1)
    rn, tn = r + 0.01 * rng.normal(size=r.shape), t + 0.01 * rng.normal(size=t.shape)
    jd = rng.uniform(0.4, 0.6, (NE, 4))
    args = (r, t, rn, tn, nodes, l, jd, 1.3e-3, 2.6e-3, 0.01, True)
    out = [(np.empty((NE, 12)), np.empty((NE, 12, 12))) for _ in range(2)]
    dk._translational_loop.serial(*args, *out[0])
    dk._translational_loop.parallel(*args, *out[1])
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)
    f, K = dk.translational_drag_all(*args)
    np.testing.assert_array_equal(f, out[0][0])
    np.testing.assert_array_equal(K, out[0][1])


def test_rotational_drag_parallel_equals_serial():
    rng, _, _, q, _, _ = _state(2)
    qn = q + 0.05 * rng.normal(size=q.shape)
    qn /= np.linalg.norm(qn, axis=1)[:, None]
    coef = rng.uniform(0.0, 1e-3, q.shape[0])
    coef[::7] = 0.0  # nodes without spin drag: no tangent block
    nn = q.shape[0]
    out = [(np.empty((nn, 3)), np.zeros((nn, 3, 3))) for _ in range(2)]
    dk._rotational_loop.serial(q, qn, coef, 0.01, True, *out[0])
    dk._rotational_loop.parallel(q, qn, coef, 0.01, True, *out[1])
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)
    m, K = dk.rotational_drag_all(q, qn, coef, 0.01, True)
    np.testing.assert_array_equal(m, out[0][0])
    np.testing.assert_array_equal(K, out[0][1])


def test_strains_parallel_equals_serial():
    rng, r, t, q, nodes, l = _state(3)
    jf = rng.uniform(0.4, 0.6, (NE, 3))
    jm = rng.uniform(0.4, 0.6, (NE, 3))
    out = [(np.empty((NE, 3, 3)), np.empty((NE, 3, 3))) for _ in range(2)]
    hk._strains_loop.serial(r, t, q, nodes, l, jf, jm, *out[0])
    hk._strains_loop.parallel(r, t, q, nodes, l, jf, jm, *out[1])
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)
        assert np.all(np.isfinite(a))
    G, Kp = hk.strains_all(r, t, q, nodes, l, jf, jm)
    np.testing.assert_array_equal(G, out[0][0])
    np.testing.assert_array_equal(Kp, out[0][1])


def test_strains_kernel_equals_the_array_implementation():
    """The tuple-arithmetic strain kernel (used twice per mixed Newton update) against
    ``tests/oracles.py: reference_strains``, its array implementation: the same
    formulas, so equal to round-off (1e-13 of the largest strain, on random states whose relative
    rotations reach ~pi and whose tangents are far from unit length)."""
    rng, r, t, q, nodes, l = _state(5)
    jf = rng.uniform(0.4, 0.6, (NE, 3))
    jm = rng.uniform(0.4, 0.6, (NE, 3))
    G, Kp = hk.strains_all(r, t, q, nodes, l, jf, jm)
    for e in range(NE):
        x, q1, q2, q3 = hk.gather(r, t, q, nodes[e])
        g0, k0 = reference_strains(x, q1, q2, q3, l[e], jf[e], jm[e])
        np.testing.assert_allclose(G[e], g0, rtol=0, atol=1e-13 * max(1.0, np.abs(g0).max()))
        np.testing.assert_allclose(Kp[e], k0, rtol=0, atol=1e-13 * max(1.0, np.abs(k0).max()))


def _links(seed):
    """Random linkers above PARALLEL_MIN_LINKS: their number and the kernels' arguments up to L0."""
    from beamfem.elements import _link_kernels as lk
    rng, r, t, q, nodes, l = _state(seed)
    nl = lk.PARALLEL_MIN_LINKS + 10
    elem = rng.integers(0, NE, (nl, 2)).astype(np.int64)
    xi = rng.uniform(-1, 1, (nl, 2))
    Q = rng.normal(size=(nl, 2, 4))
    Q /= np.linalg.norm(Q, axis=2)[:, :, None]
    return nl, (r, t, q, nodes, l, elem, xi, Q, rng.normal(size=(nl, 3)), rng.uniform(0.08, 0.12, nl))


def test_link_strains_parallel_equals_serial():
    from beamfem.elements import _link_kernels as lk
    nl, args = _links(6)
    out = [(np.empty((nl, 3)), np.empty((nl, 3))) for _ in range(2)]
    lk._link_strains_loop.serial(*args, *out[0])
    lk._link_strains_loop.parallel(*args, *out[1])
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)
        assert np.all(np.isfinite(a))
    G, Kp = lk.link_strains_all(*args)
    np.testing.assert_array_equal(G, out[0][0])
    np.testing.assert_array_equal(Kp, out[0][1])


def test_spot_states_parallel_equals_serial():
    from beamfem.elements import _link_kernels as lk
    rng, r, t, q, nodes, l = _state(4)
    n = lk.PARALLEL_MIN_SPOTS + 10
    elem = rng.integers(0, NE, n).astype(np.int64)
    xi = rng.uniform(-1, 1, n)
    out = [(np.empty((n, 3)), np.empty((n, 3))) for _ in range(2)]
    lk._spot_states_loop.serial(r, t, q, nodes, l, elem, xi, *out[0])
    lk._spot_states_loop.parallel(r, t, q, nodes, l, elem, xi, *out[1])
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)
    pos, g1 = lk.spot_states_all(r, t, q, nodes, l, elem, xi)
    np.testing.assert_array_equal(pos, out[0][0])
    np.testing.assert_array_equal(g1, out[0][1])


def test_element_evaluation_parallel_equals_serial():
    rng, r, t, q, nodes, l = _state(7)
    jf = rng.uniform(0.4, 0.6, (NE, 3))
    jm = rng.uniform(0.4, 0.6, (NE, 3))
    g0 = np.tile([1.0, 0.0, 0.0], (NE, 3, 1)) + 0.01 * rng.normal(size=(NE, 3, 3))
    k0 = 0.01 * rng.normal(size=(NE, 3, 3))
    cf = np.tile([1.9e2, 7.3e1, 7.3e1], (NE, 1))
    cm = np.tile([2.2e-2, 2.85e-2, 2.85e-2], (NE, 1))
    sF, sM = hk._no_stresses()
    args = (r, t, q, nodes, l, jf, jm, g0, k0, cf, cm, True, sF, sM, False)
    serial, parallel = hk._evaluate_loop.serial(*args), hk._evaluate_loop.parallel(*args)
    for a, b in zip(serial, parallel):
        np.testing.assert_array_equal(a, b)
        assert np.all(np.isfinite(a))
    for a, b in zip(hk.evaluate_all(*args[:11], True), serial):
        np.testing.assert_array_equal(a, b)


def test_linker_evaluation_parallel_equals_serial():
    from beamfem.elements import _link_kernels as lk
    from beamfem.elements.linker import default_stiffness
    stiff = default_stiffness()
    _, args = _links(8)
    args = (*args, stiff.cf, stiff.cm)
    none = np.zeros((1, 3))
    loop = lk._evaluate_links_loop
    serial, parallel = loop.serial(*args, True, none, none, False), loop.parallel(*args, True, none, none, False)
    for a, b in zip(serial, parallel):
        np.testing.assert_array_equal(a, b)
        assert np.all(np.isfinite(a))
    for a, b in zip(lk.evaluate_links(*args, True), serial):
        np.testing.assert_array_equal(a, b)


def test_one_numba_thread_takes_the_serial_loops(monkeypatch):
    """On one numba thread the wrappers take the serial loop whatever the size (a campaign worker
    then never compiles a parallel twin); on two, the parallel one from the threshold on."""
    import numba
    import pytest
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs two numba threads")
    calls = []
    monkeypatch.setattr(dk._rotational_loop, "parallel", lambda *a: calls.append("parallel"))
    monkeypatch.setattr(dk._rotational_loop, "serial", lambda *a: calls.append("serial"))
    _, _, _, q, _, _ = _state(5)
    before = numba.get_num_threads()
    try:
        for n in (1, 2):
            numba.set_num_threads(n)
            dk.rotational_drag_all(q, q, 1.0, 0.01, False)
            dk.rotational_drag_all(q[:10], q[:10], 1.0, 0.01, False)
    finally:
        numba.set_num_threads(before)
    assert calls == ["serial", "serial", "parallel", "serial"]


def test_linker_at_nodes_evaluation_parallel_equals_serial():
    from beamfem.elements import _link_kernels as lk
    from beamfem.elements.linker import default_stiffness
    stiff = default_stiffness()
    rng, r, t, q, nodes, l = _state(9)
    n = 300
    link_nodes = rng.integers(0, r.shape[0], size=(n, 2)).astype(np.int64)
    Q = rng.normal(size=(n, 2, 4))
    Q /= np.linalg.norm(Q, axis=2, keepdims=True)
    shift = np.zeros((n, 3))
    L0 = rng.uniform(0.05, 0.15, n)
    none = np.zeros((1, 3))
    args = (r, q, link_nodes, Q, shift, L0, stiff.cf, stiff.cm, True, none, none, False)
    loop = lk._links_at_nodes_loop
    serial, parallel = loop.serial(*args), loop.parallel(*args)
    for a, b in zip(serial, parallel):
        np.testing.assert_array_equal(a, b)
        assert np.all(np.isfinite(a))
    for a, b in zip(lk.evaluate_links_at_nodes(*args[:9]), serial):
        np.testing.assert_array_equal(a, b)

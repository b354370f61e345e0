"""The analytic element tangents against their complex-step references and finite differences.

``_hsr_kernels.tangent`` (analytic chain rule through the flat variables) must equal
``tangent_complex_step`` (exact to round-off) in arbitrary states: large relative rotations
(|Psi_i| up to 2.9 rad, |psi| at the points past the series threshold of the coefficients),
curved references, arbitrary (nonzero) reference strains, anisotropic stiffness, and near the
small-angle series branches.  Likewise the linker kernels (``_link_kernels``).
"""
import numpy as np
import pytest

import oracles
from beamfem import _rotations as rot
from beamfem.elements import _hsr_kernels as hk
from beamfem.elements import _link_kernels as lk
from beamfem.elements.linker import Crosslinks, default_stiffness
from beamfem.model import BeamModel, Stiffness

ACTIN = Stiffness.from_material(1e9, 1e9 / 2.6, 1.9e-7, 2.85e-11, 2.85e-11, 5.7e-11)


def unit(rng):
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def random_element_state(rng, a1, a2, stiff_contrast=1.0):
    """Kernel arguments of one element with |Psi_1| = a1, |Psi_2| = a2 (rad), a random middle
    triad, random positions/tangents of O(1) um, random Jacobians and reference strains."""
    q3 = rot.quat_from_rotvec(rng.uniform(0.2, 3.0) * unit(rng))
    q1 = rot.quat_mul(q3, rot.quat_from_rotvec(a1 * unit(rng)))
    q2 = rot.quat_mul(q3, rot.quat_from_rotvec(a2 * unit(rng)))
    x = rng.uniform(-1.0, 1.0, 12)
    l = rng.uniform(0.5, 1.5)
    jf = rng.uniform(0.3, 0.8, 3)
    jm = rng.uniform(0.3, 0.8, 3)
    g0 = np.array([1.0, 0.0, 0.0]) + 0.2 * rng.normal(size=(3, 3))
    k0 = 0.8 * rng.normal(size=(3, 3))
    cf = rng.uniform(10.0, 60.0, 3) * stiff_contrast
    cm = rng.uniform(0.5, 2.0, 3)
    return x, q1, q2, q3, l, jf, jm, g0, k0, cf, cm


def column_errors(K, Kref):
    """Per-column relative difference |K_k - Kref_k| / |Kref_k|."""
    return np.linalg.norm(K - Kref, axis=0) / np.linalg.norm(Kref, axis=0)


# |Psi_i| pairs: both large (the ~2.5 rad of strongly twisted elements and beyond), mixed, near
# the coefficient-series threshold (|psi| = 1 rad), small (series branches), exactly zero
ANGLES = [(2.5, 2.5), (2.9, 0.4), (1.0, 1.0 + 1e-9), (0.999, 1.2), (1e-3, 2e-3), (0.0, 0.0)]


@pytest.mark.parametrize("angles", ANGLES, ids=[f"{a:g}-{b:g}" for a, b in ANGLES])
@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("contrast", [1.0, 1e4], ids=["moderate", "actin-like"])
def test_hsr_tangent_equals_complex_step(angles, seed, contrast):
    rng = np.random.default_rng(100 * seed + int(10 * angles[0]))
    args = random_element_state(rng, *angles, stiff_contrast=contrast)
    Kc = oracles.tangent_complex_step(*args)
    K = hk.tangent(*args)
    # both are exact to round-off; 1e-9 per column leaves room for the conditioning of T^{-1}
    # near pi and the stiffness contrast (measured: < 1e-12)
    err = column_errors(K, Kc)
    assert err.max() <= 1e-9, f"column {err.argmax()}: {err.max():.2e}"


@pytest.mark.parametrize("angles", ANGLES, ids=[f"{a:g}-{b:g}" for a, b in ANGLES])
@pytest.mark.parametrize("seed", range(2))
def test_hsr_residual_equals_the_array_implementation(angles, seed):
    """The tuple-kernel residual equals ``oracles.residual_arrays`` (small numpy arrays, explicit
    matrices): two implementations of the same equations, equal to round-off (1e-12 of |R|; a
    wrong term would be O(|R|))."""
    rng = np.random.default_rng(50 + seed)
    args = random_element_state(rng, *angles)
    r = hk.residual(*args)
    np.testing.assert_allclose(r, oracles.residual_arrays(*args), rtol=0, atol=1e-12 * np.abs(r).max())


@pytest.mark.parametrize("angles", ANGLES, ids=[f"{a:g}-{b:g}" for a, b in ANGLES])
def test_hsr_energies_equal_the_array_implementation(angles):
    """``HSRElements.energies`` (the quadrature over the tuple kernel's strains, vectorized over
    elements) equals ``oracles.energy_parts`` per part, element by element: 8 random elements in
    one set, round-off (1e-12 of the largest part; a wrong weight, Jacobian or stiffness component
    would be O(1))."""
    from beamfem.elements.hsr import HSRElements
    rng = np.random.default_rng(7 + int(10 * angles[0]))
    states = [random_element_state(rng, *angles) for _ in range(8)]
    node_r = np.concatenate([np.stack([x[0:3], x[6:9], np.zeros(3)]) for x, *_ in states])
    node_t = np.concatenate([np.stack([x[3:6], x[9:12], np.zeros(3)]) for x, *_ in states])
    node_q = np.concatenate([np.stack([q1, q2, q3]) for _, q1, q2, q3, *_ in states])
    nodes = np.arange(3 * len(states)).reshape(-1, 3)
    col = [np.array([a[k] for a in states]) for k in range(4, 11)]
    el = HSRElements(nodes, np.zeros((len(states), 21), np.int64), *col)
    got = el.energies(node_r, node_t, node_q)
    want = np.array([oracles.energy_parts(*a) for a in states])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())


def deformed_model(rng, geometry, stiffness, n_el=2, amp=0.3, rot_amp=2.5):
    m = BeamModel.from_polylines([geometry], n_el, stiffness)
    L = m.filaments[0].length
    b = m.node_boundary
    m.node_r[b] += amp * L * rng.uniform(-1, 1, size=(int(b.sum()), 3))
    for i in np.nonzero(b)[0]:
        m.node_t[i] = (1.0 + rng.uniform(-0.3, 0.3)) * (rot.rotmat_from_rotvec(rng.uniform(-0.6, 0.6, 3)) @ m.node_t[i])
    for i in range(len(m.node_q)):
        m.node_q[i] = rot.quat_mul(rot.quat_from_rotvec(rng.uniform(0.3, rot_amp) * unit(rng)), m.node_q[i])
    return m


CURVED = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.9, 0.25, 0.15]])
HELIX = np.array([[np.cos(t), np.sin(t), 0.3 * t] for t in np.linspace(0.0, 2.0, 9)])


@pytest.mark.parametrize("geometry", [CURVED, HELIX], ids=["curved", "helix"])
@pytest.mark.parametrize("seed", range(3))
def test_hsr_tangent_on_deformed_curved_models(geometry, seed):
    """Model-level: curved reference configurations (nonzero K_0 from the geometry), every
    triad rotated by up to 2.5 rad, the F-actin section."""
    rng = np.random.default_rng(seed)
    m = deformed_model(rng, geometry, ACTIN)
    el = m.elements
    assert np.abs(el.k0).max() > 0.1  # the reference is curved
    worst = 0.0
    for e in range(el.n):
        x, q1, q2, q3 = hk.gather(m.node_r, m.node_t, m.node_q, el.nodes[e])
        args = (x, q1, q2, q3, el.l[e], el.jf[e], el.jm[e], el.g0[e], el.k0[e], el.cf[e], el.cm[e])
        worst = max(worst, column_errors(hk.tangent(*args), oracles.tangent_complex_step(*args)).max())
    assert worst <= 1e-9


def perturbed_residual(args, k, h):
    """Residual with DOF k perturbed by h (multiplicatively for rotations, q <- exp(h e) q)."""
    x, q1, q2, q3 = (a.copy() for a in args[:4])
    xoff = (0, -1, 3, 6, -1, 9, -1)
    grp, c = divmod(k, 3)
    if xoff[grp] >= 0:
        x[xoff[grp] + c] += h
    else:
        v = np.zeros(3)
        v[c] = h
        dq = rot.quat_from_rotvec(v)
        if grp == 1:
            q1 = rot.quat_mul(dq, q1)
        elif grp == 4:
            q2 = rot.quat_mul(dq, q2)
        else:
            q3 = rot.quat_mul(dq, q3)
    return hk.residual(x, q1, q2, q3, *args[4:])


@pytest.mark.parametrize("angles", [(2.5, 2.5), (0.7, 1.9), (1e-3, 0.0)], ids=["large", "mixed", "small"])
@pytest.mark.parametrize("seed", range(3))
def test_hsr_tangent_equals_central_differences(angles, seed):
    rng = np.random.default_rng(seed)
    args = random_element_state(rng, *angles)
    K = hk.tangent(*args)
    h = 1e-6  # truncation ~h^2 ~ 1e-12, round-off ~eps |R| / h ~ 1e-10 relative
    Kfd = np.column_stack([(perturbed_residual(args, k, h) - perturbed_residual(args, k, -h)) / (2 * h)
                           for k in range(hk.NDOF)])
    assert column_errors(K, Kfd).max() <= 1e-6


def test_coefficient_bundle_at_zero():
    exact = (1.0, 1 / 2, 1 / 6, -1 / 12, -1 / 60, 1 / 90, 1 / 630)  # the series' leading terms
    assert np.allclose(rot.coef_bundle(0.0), exact, rtol=1e-15, atol=0.0)


@pytest.mark.parametrize("x", [1e-8, 0.3, 0.999999, 1.000001, 2.0, 6.25, 9.8])
def test_coefficient_bundle(x):
    mp = pytest.importorskip("mpmath")
    mp.mp.dps = 60
    X = mp.mpf(x)
    a = lambda y: mp.sqrt(y)
    fns = [lambda y: mp.sin(a(y)) / a(y), lambda y: (1 - mp.cos(a(y))) / y,
           lambda y: (a(y) - mp.sin(a(y))) / y ** 1.5]
    fns += [lambda y, f=f: 2 * mp.diff(f, y) for f in fns[1:]]
    fns += [lambda y, f=f: 4 * mp.diff(f, y, 2) for f in fns[1:3]]
    got = rot.coef_bundle(x)
    for k, (g, f) in enumerate(zip(got, fns)):
        ref = float(f(X))
        # closed forms cancel by up to ~50x just above the series threshold (ddc2 at x = 1)
        assert abs(g - ref) <= 1e-12 * abs(ref), (k, g, ref)
# ------------------------------------------------------------------------------------------
# linkers
# ------------------------------------------------------------------------------------------

def random_link(rng, rot_amp=1.2):
    qa = rot.quat_from_rotvec(rng.uniform(0.0, 3.0) * unit(rng))
    qb = rot.quat_from_rotvec(rng.uniform(0.0, 3.0) * unit(rng))
    Qa = rot.quat_from_rotvec(rng.uniform(0.0, rot_amp) * unit(rng))
    Qb = rot.quat_from_rotvec(rng.uniform(0.0, rot_amp) * unit(rng))
    pa = rng.normal(size=3)
    shift = rng.normal(size=3)  # a periodic image: d = p_b + shift - p_a stays short
    pb = pa - shift + 0.1 * rng.normal(size=3)
    L0 = rng.uniform(0.05, 0.2)
    st = default_stiffness()
    return pa, qa, pb, qb, Qa, Qb, shift, L0, st.cf, st.cm


@pytest.mark.parametrize("seed", range(6))
def test_link_stiffness_equals_complex_step(seed):
    rng = np.random.default_rng(seed)
    args = random_link(rng)
    Kc = oracles.link_stiffness_complex_step(*args)
    K = lk.link_stiffness(*args)
    assert column_errors(K, Kc).max() <= 1e-9


def linker_network(rng, n_links=6):
    polys = [np.array([[0.0, 0, 0], [1.0, 0.1, 0], [2.0, 0, 0.1]]),
             np.array([[0.5, 0.1, -0.5], [0.6, 0.0, 0.5], [0.5, 0.2, 1.5]])]
    m = BeamModel.from_polylines(polys, 2, ACTIN)
    cl = Crosslinks(m, default_stiffness())
    for _ in range(n_links):
        ea, eb = rng.integers(0, 2), rng.integers(2, 4)
        cl.add((int(ea), rng.uniform(-1, 1)), (int(eb), rng.uniform(-1, 1)))
    # deform: filaments move and twist (links stretch, bend, twist)
    b = m.node_boundary
    m.node_r[b] += 0.05 * rng.normal(size=(int(b.sum()), 3))
    for i in range(len(m.node_q)):
        m.node_q[i] = rot.quat_mul(rot.quat_from_rotvec(rng.uniform(0.1, 1.5) * unit(rng)), m.node_q[i])
    return m, cl


@pytest.mark.parametrize("seed", range(4))
def test_evaluate_links_equals_reference(seed):
    """The fast assembly of linker residuals and tangents (42 x 42) == the complex-step one."""
    rng = np.random.default_rng(seed)
    m, cl = linker_network(rng)
    args = cl._args()
    res, kt = lk.evaluate_links(*args, True)
    res_ref, kt_ref = oracles.evaluate_links_reference(*args, True)
    scale = np.abs(res_ref).max()
    assert np.abs(res - res_ref).max() <= 1e-12 * scale
    for k in range(cl.n):
        assert column_errors(kt[k], kt_ref[k])[np.linalg.norm(kt_ref[k], axis=0) > 0].max() <= 1e-9
        assert np.all(kt[k][:, np.linalg.norm(kt_ref[k], axis=0) == 0] == 0.0)
    res2, kt2 = lk.evaluate_links(*args, False)
    assert kt2.shape[0] == 0 and np.abs(res2 - res).max() == 0.0

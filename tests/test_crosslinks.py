"""Crosslink beams between spots inside HSR elements: stress-free birth, spot-load balance and
objectivity, beam-theory stiffness, periodic images.  The generic element properties (tangent
against central differences, rigid-body modes, objectivity, patch tests) are in
test_beam_element.py, which runs them on the linker as on the beam element."""
import numpy as np
import pytest

import oracles
from beamfem import _rotations as rot
from beamfem.elements import _link_kernels as lk
from beamfem.elements.linker import Crosslinks, default_stiffness
from beamfem.model import BeamModel, Stiffness

ACTIN = Stiffness.from_material(1e9, 1e9 / 2.6, 1.9e-7, 2.85e-11, 2.85e-11, 5.7e-11)


def two_filaments(gap=0.1, angle=np.pi / 2):
    a = np.array([[0.0, 0, 0], [4.0, 0, 0]])
    d = np.array([np.cos(angle), np.sin(angle), 0.0]) if angle != np.pi / 2 else np.array([0.0, 0, 1.0])
    c = np.array([1.3, gap, 0.0])
    b = np.array([c - 2.0 * d, c + 2.0 * d])
    return BeamModel.from_polylines([a, b], 4, ACTIN)


def link(m, shift=(0.0, 0.0, 0.0)):
    cl = Crosslinks(m, default_stiffness())
    # spot a: filament 0 at s = 1.3 (element 1, xi = -0.4); spot b: filament 1 at s = 2.0 (node between el. 5/6)
    e_a, xi_a = m.locate(0, 1.3)
    e_b, xi_b = m.locate(1, 2.0)
    cl.add((e_a, xi_a), (e_b, xi_b), shift)
    return cl


def rigid_motion(m, R, t):
    q = rot.quat_from_rotmat(R)
    b = m.node_boundary
    m.node_r[b] = m.node_r[b] @ R.T + t
    m.node_t[b] = m.node_t[b] @ R.T
    m.node_q[:] = [rot.quat_mul(q, qi) for qi in m.node_q]


def random_rotation(rng):
    return rot.rotmat_from_rotvec(rng.normal(size=3) * 1.2)


def test_born_stress_free_with_the_current_spot_distance():
    m = two_filaments()
    cl = link(m)
    assert cl.L0[0] == pytest.approx(0.1, rel=1e-12)  # spots (1.3, 0, 0) and (1.3, 0.1, 0): mid of filament 1
    (res, _), _ = cl.evaluate(False)  # the general group (its spot is inside an element)
    U, F = cl.forces()
    # round-off of EA * (|d|/L0 - 1) with EA_l = 6.2e3 pN: 1e-12 pN
    assert np.abs(res).max() < 1e-10 and abs(U[0]) < 1e-20 and np.abs(F).max() < 1e-10


def test_forces_and_moments_balance_and_are_objective():
    rng = np.random.default_rng(5)
    m = two_filaments()
    cl = link(m)
    m.apply_increment(0.01 * rng.normal(size=m.ndof))
    pa, qa = cl.spot(cl.elem[0, 0], cl.xi[0, 0])
    pb, qb = cl.spot(cl.elem[0, 1], cl.xi[0, 1])
    g = oracles.link_gradient(pa, qa, pb, qb, cl.Q[0, 0], cl.Q[0, 1], cl.shift[0], cl.L0[0],
                         cl.stiffness.cf, cl.stiffness.cm)
    fa, ma, fb, mb = g[0:3], g[3:6], g[6:9], g[9:12]
    scale = np.abs(g).max()
    assert scale > 1e-3  # the deformation does load the linker
    np.testing.assert_allclose(fa + fb, 0, atol=1e-12 * scale)
    np.testing.assert_allclose(np.cross(pa, fa) + ma + np.cross(pb, fb) + mb, 0, atol=1e-11 * scale)
    U0, F0 = cl.forces()
    R = random_rotation(rng)
    rigid_motion(m, R, rng.normal(size=3))
    U1, F1 = cl.forces()
    assert U1[0] == pytest.approx(U0[0], rel=1e-10)
    np.testing.assert_allclose(F1, F0, atol=1e-10 * np.abs(F0).max())  # material components


def test_axial_and_transverse_stiffness_of_a_straight_linker():
    """End b displaced along / across the linker with end a clamped: EA/L and 12 EI/L^3."""
    st = default_stiffness()
    L0 = 0.1
    qI = np.array([1.0, 0, 0, 0])
    z = np.zeros(3)
    pa, pb = np.zeros(3), np.array([L0, 0, 0])
    K = lk.link_stiffness(pa, qI, pb, qI, qI, qI, z, L0, st.cf, st.cm)
    assert K[6, 6] == pytest.approx(st.EA / L0, rel=1e-10)
    # transverse with the end rotation free: 1-point SR element with shear, k = 1/(L^3/(12 EI) + L/GA)
    Kbb = K[6:12, 6:12]
    k_free = 1.0 / np.linalg.inv(Kbb)[1, 1]
    assert k_free == pytest.approx(1.0 / (L0 ** 3 / (3 * st.EI3) * 0.75 + L0 / st.GA2), rel=1e-6)
    np.testing.assert_allclose(K, K.T, atol=1e-9 * np.abs(K).max())  # symmetric at the stress-free state


def test_periodic_image_shift_gives_identical_forces():
    """Spot b's filament moved by a box vector, the crosslink's shift compensating: same forces."""
    box = np.array([3.0, 3.0, 3.0])
    rng = np.random.default_rng(7)
    m1 = two_filaments()
    cl1 = link(m1)
    du = 0.01 * rng.normal(size=m1.ndof)
    m1.apply_increment(du)
    m2 = two_filaments()
    b = m2.node_boundary.copy()
    b[: len(m2.node_r) // 2] = False  # nodes of filament 1 only
    m2.node_r[b] += np.array([1, -2, 1]) * box
    m2.reference = (m2.node_r.copy(), m2.node_t.copy(), m2.node_q.copy())
    cl2 = link(m2, shift=-np.array([1, -2, 1]) * box)
    m2.apply_increment(du)
    (r1, _), _ = cl1.evaluate(False)
    (r2, _), _ = cl2.evaluate(False)
    np.testing.assert_allclose(r2, r1, atol=1e-9 * np.abs(r1).max())
    # and a filament shifted by a box vector keeps its elastic energy
    np.testing.assert_allclose(m2.element_energies(), m1.element_energies(), rtol=1e-9, atol=1e-18)


@pytest.mark.parametrize("xi_a, xi_b", [(1.0, -1.0), (-1.0, 1.0), (1.0 - 1e-14, 1.0)])
def test_a_crosslink_between_element_ends_is_assembled_on_its_two_nodes(xi_a, xi_b):
    """Both spots at element ends (within END_TOL): the crosslink's vector and tangent live on the
    12 DOFs of those two nodes (position, rotation), and assembled there they equal the assembly of
    the whole 42-DOF kernel output to round-off, in a deformed state; a crosslink with a spot
    inside an element stays in the general group."""
    from beamfem.assembly import Assembler
    rng = np.random.default_rng(4)
    m = two_filaments()
    cl = Crosslinks(m, default_stiffness())
    cl.add((1, xi_a), (5, xi_b))  # at nodes
    cl.add(m.locate(0, 2.6), m.locate(1, 1.1))  # inside elements
    m.apply_increment(0.01 * rng.normal(size=m.ndof))
    general, at_nodes, local = cl.groups()
    assert general.tolist() == [1] and at_nodes.tolist() == [0] and local.shape == (1, 12)
    maps = cl.dofmaps
    assert [d.shape for d in maps] == [(1, 42), (1, 12)]
    vecs, blocks = cl.evaluate(True)
    got = Assembler(m.ndof, maps)
    K = got.matrix(blocks).toarray()
    R = got.vector(vecs)
    res, kt = lk.evaluate_links(*cl._args(), True)  # the whole 42-DOF outputs of both
    d = m.elements.dofs
    full = [np.hstack([d[cl.elem[:, 0]], d[cl.elem[:, 1]]])]
    ref = Assembler(m.ndof, full)
    K_ref = ref.matrix([kt]).toarray()
    R_ref = ref.vector([res])
    assert np.abs(K_ref).max() > 1.0 and np.abs(R_ref).max() > 1e-3  # the deformation loads them
    np.testing.assert_allclose(K, K_ref, rtol=0, atol=1e-11 * np.abs(K_ref).max())
    np.testing.assert_allclose(R, R_ref, rtol=0, atol=1e-11 * np.abs(R_ref).max())
    # the at-nodes crosslink alone touches only the 12 DOFs of its two nodes
    only = Assembler(m.ndof, [maps[1]]).matrix([blocks[1]])
    assert set(np.unique(only.nonzero()[0])) <= set(maps[1][0].tolist())


def test_a_crosslink_between_element_ends_takes_given_stresses_as_the_general_kernel():
    """The mixed tangent (stresses given, ``beamfem.mixed``) of a crosslink between two nodes equals
    the 12 node columns of the general 42-DOF kernel's, with the same stresses, to round-off, and
    its residual stays the ordinary one."""
    rng = np.random.default_rng(8)
    m = two_filaments()
    cl = Crosslinks(m, default_stiffness())
    cl.add((1, 1.0), (5, -1.0))
    cl.add(m.locate(0, 2.6), m.locate(1, 1.1))
    m.apply_increment(0.01 * rng.normal(size=m.ndof))
    stresses = tuple(rng.normal(size=(cl.n, 3)) * s for s in (10.0, 1.0))
    (_, rn), (_, kn) = cl.evaluate(True, stresses)
    (_, rn0), _ = cl.evaluate(False)
    general, at_nodes, local = cl.groups()
    res, kt = lk.evaluate_links_mixed(*cl._args(), *stresses)
    ref_k = kt[at_nodes[:, None, None], local[:, :, None], local[:, None, :]]
    ref_r = np.take_along_axis(res[at_nodes], local, axis=1)
    assert np.abs(ref_k).max() > 1.0
    np.testing.assert_allclose(kn, ref_k, rtol=0, atol=1e-11 * np.abs(ref_k).max())
    np.testing.assert_allclose(rn, ref_r, rtol=0, atol=1e-11 * np.abs(ref_r).max())
    np.testing.assert_array_equal(rn, rn0)

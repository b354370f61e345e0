"""Element-level property tests of the elements (consistency, invariance, rigid-body modes, patches).

Every generic test loops over ``ELEMENTS``, a registry of element cases, each declaring its local
DOF layout as data (``hsr.LAYOUT``, ``linker.LAYOUT``: ((field, element node), ...), 3 DOFs per
entry) and a builder of a small model exposing the element interface the tests use
(``evaluate``, ``element_energies``, ``apply_increment``, ``node_r/node_t/node_q``,
``state/set_state``, ``elements.nodes/.dofs/.n/.l/.cf/.cm``, ``node_field_dofs``).  The beam
element (HSR) is a ``BeamModel``; the linker is ``LinkedPair``: two filaments joined by one
crosslink, its "element" the linker with the 42 DOFs of the two HSR elements it binds.  A new
element type needs only an ``ElementCase`` entry.

The tests work on the model's own data (nodal state, element DOF maps) and perturb the state
explicitly (positions and tangents additively, triads multiplicatively
``q <- quat(exp(eps e_k)) q``), so they do not depend on ``apply_increment`` (which has its own
test) nor on the element's internals.  The tests that read the interpolated fields along an
element (``post``: strains, quadrature, the beam patch tests) are the beam's; the linker has its
own patch tests (stretch, twist, bending: exact states of its one-point kinematics).

Tolerances are stated where they are used; "round-off" means a bound of a few thousand times
machine epsilon relative to the scale named in the comment.
"""
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Callable

import numpy as np
import pytest

from beamfem import _rotations as rot
from beamfem import post
from beamfem.elements import hsr, linker
from beamfem.model import BeamModel, Stiffness

EPS = np.finfo(float).eps


# ------------------------------------------------------------------------------------------
# registry of element cases
# ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ElementCase:
    """One element type under test.

    build(polylines, n_elements, stiffness) -> model (stress-free in the given geometry);
    layout: element DOF layout, ((field, element-node), ...) with 3 DOFs per entry, fields
    'r' (position), 't' (tangent, additive) and 'theta' (spatial rotation increment,
    multiplicative); stress_free_rank: rank of the tangent in a stress-free state (the number
    of independent strain modes: 21 - 6 rigid modes for the beam, the 6 strains of the linker's
    one integration point); beam_fields: the element interpolates fields along its length that
    ``post`` reads (strain, quadrature and beam patch tests); has_shear / has_torsion: which
    patch tests apply; force_rule / moment_rule: the quadrature (points, weights on [-1, 1]) the
    element's energy must use for the force (Gamma) and moment (K) terms, as specified (not read
    from the implementation).
    """
    name: str
    build: Callable
    layout: tuple
    force_rule: tuple
    moment_rule: tuple
    stress_free_rank: int
    beam_fields: bool = True
    has_shear: bool = True
    has_torsion: bool = True


LOBATTO3 = (np.array([-1.0, 0.0, 1.0]), np.array([1.0, 4.0, 1.0]) / 3.0)
GAUSS3 = (np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)]), np.array([5.0, 8.0, 5.0]) / 9.0)
MIDPOINT = (np.array([0.0]), np.array([2.0]))


class LinkedPair:
    """Two filaments (a BeamModel) joined by one crosslink, seen as a one-element model.

    Everything but the element interface is the beam model's (``__getattr__``); the element is the
    linker: ``evaluate`` returns its residual (1, 42) and tangent (1, 42, 42), ``element_energies``
    its energy (1, 1), ``elements.nodes`` the six nodes of ``linker.LAYOUT``.
    """

    def __init__(self, model, links):
        self.model, self.links = model, links
        s = links.stiffness
        self.elements = SimpleNamespace(
            nodes=np.hstack([model.elements.nodes[links.elem[:, 0]], model.elements.nodes[links.elem[:, 1]]]),
            dofs=links.dofmaps[0], n=links.n, l=links.L0, cf=np.atleast_2d(s.cf), cm=np.atleast_2d(s.cm))

    def __getattr__(self, name):
        return getattr(self.model, name)

    def evaluate(self, tangent=True):
        res, kt = self.links.evaluate(tangent)
        return res[0], (kt[0] if tangent else None)

    def element_energies(self):
        return self.links.forces()[0][:, None]


# spots of the linker: filament 0 at xi = 0.3 of its first element, filament 1 at xi = -0.45
LINK_XI = (0.3, -0.45)
# the second filament: the first turned by 1.2 rad about a skew axis and moved off by ~0.5 um
PARTNER_ROTATION = rot.rotmat_from_rotvec(1.2 * np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8]))
PARTNER_OFFSET = np.array([0.05, 0.4, -0.3])


def linked_pair(polylines, n_elements, stiffness):
    """Each filament of ``polylines`` and a turned, displaced copy of it, linked stress-free at
    ``LINK_XI``; the linker's stiffness is ``stiffness`` too."""
    poly = polylines[0]
    m = BeamModel.from_polylines([poly, poly @ PARTNER_ROTATION.T + PARTNER_OFFSET], n_elements, stiffness)
    links = linker.Crosslinks(m, stiffness)
    links.add((int(m.filaments[0].elements[0]), LINK_XI[0]), (int(m.filaments[1].elements[0]), LINK_XI[1]))
    return LinkedPair(m, links)


ELEMENTS = [
    # docs/model.md section 2: force terms 3-point Lobatto, moment terms 3-point Gauss
    ElementCase("hsr", BeamModel.from_polylines, hsr.LAYOUT, LOBATTO3, GAUSS3, stress_free_rank=15),
    # _link_kernels: one integration point at the middle of the linker
    ElementCase("linker", linked_pair, linker.LAYOUT, MIDPOINT, MIDPOINT, stress_free_rank=6,
                beam_fields=False),
]
BEAMS = [c for c in ELEMENTS if c.beam_fields]

CASE_IDS = [c.name for c in ELEMENTS]

# anisotropic, moderate stiffnesses (pN, pN um^2): every strain enters with a distinct weight,
# so a term landing on the wrong axis or missing shows; EA/EI = 50 keeps all energy parts within a
# few decades of each other in the random states, so FD checks see the bending terms too
STIFF = Stiffness(EA=50.0, GA2=20.0, GA3=30.0, GIp=0.8, EI2=1.0, EI3=1.7)
# the paper's F-actin section (E = 1e9, nu = 0.3): EA l^2/EI = 6.7e3 per 1 um element
ACTIN = Stiffness.from_material(1e9, 1e9 / 2.6, 1.9e-7, 2.85e-11, 2.85e-11, 5.7e-11)

STRAIGHT = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
# oblique straight filament and a curved one (polyline vertex -> curved reference elements)
OBLIQUE = np.array([[0.1, -0.2, 0.3], [0.1 + 0.6, -0.2 + 0.48, 0.3 - 0.64]])
CURVED = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.9, 0.25, 0.15]])

GEOMETRIES = {"straight": STRAIGHT, "oblique": OBLIQUE, "curved": CURVED}


# ------------------------------------------------------------------------------------------
# generic helpers (only the model interface)
# ------------------------------------------------------------------------------------------

def random_rotation(rng, angle=None):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    a = rng.uniform(0.5, 3.0) if angle is None else angle
    return a * axis


def element_dof_fields(case, model, e):
    """For each of the element's local DOFs: (node, field, component)."""
    nodes = model.elements.nodes[e]
    out = []
    for fieldname, en in case.layout:
        out.extend((int(nodes[en]), fieldname, c) for c in range(3))
    return out


def perturb(model, node, fieldname, comp, h):
    """Additive for r, t; multiplicative spatial rotation q <- quat(exp(h e_comp)) q for theta."""
    if fieldname == "r":
        model.node_r[node, comp] += h
    elif fieldname == "t":
        model.node_t[node, comp] += h
    elif fieldname == "theta":
        v = np.zeros(3)
        v[comp] = h
        model.node_q[node] = rot.quat_mul(rot.quat_from_rotvec(v), model.node_q[node])
    else:
        raise ValueError(fieldname)


def element_res_tan(model, e):
    res, kt = model.evaluate(tangent=True)
    return res[e].copy(), kt[e].copy()


def element_energy(model, e):
    return float(model.element_energies()[e].sum())


def deform_randomly(model, rng, amp=0.3, rot_amp=1.0):
    """A strongly deformed state: positions moved by ~amp L, tangents rotated, stretched by up
    to +-30 % and tilted, every triad rotated by a random rotation of up to rot_amp rad (the
    middle-node relative rotations stay below pi, as the triad interpolation requires)."""
    L = max(f.length for f in model.filaments)
    b = model.node_boundary
    nb = int(b.sum())
    model.node_r[b] += amp * L * rng.uniform(-1, 1, size=(nb, 3))
    for i in np.nonzero(b)[0]:
        R = rot.rotmat_from_rotvec(rng.uniform(-0.6, 0.6, size=3))
        model.node_t[i] = (1.0 + rng.uniform(-0.3, 0.3)) * (R @ model.node_t[i])
    for i in range(len(model.node_q)):
        v = rng.normal(size=3)
        v *= rng.uniform(0.3, rot_amp) / np.linalg.norm(v)
        model.node_q[i] = rot.quat_mul(rot.quat_from_rotvec(v), model.node_q[i])


def rigid_transform(model, R, c):
    """r <- R r + c, t <- R t, q <- quat(R) q for every node."""
    qR = rot.quat_from_rotmat(R)
    b = model.node_boundary
    model.node_r[b] = model.node_r[b] @ R.T + c
    model.node_t[b] = model.node_t[b] @ R.T
    for i in range(len(model.node_q)):
        model.node_q[i] = rot.quat_mul(qR, model.node_q[i])


def block_rotation(case, R):
    """The local-DOF rotation blockdiag(R, R, ...) (every 3-block is a spatial vector)."""
    return np.kron(np.eye(len(case.layout)), R)


def resultant_scale(model, e):
    """A force-residual scale of the element: its largest stiffness over its length, pN."""
    el = model.elements
    return max(el.cf[e].max(), el.cm[e].max() / el.l[e] ** 2)


# ------------------------------------------------------------------------------------------
# consistency: tangent and residual against finite differences
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("case", ELEMENTS, ids=CASE_IDS)
@pytest.mark.parametrize("geometry", list(GEOMETRIES))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_tangent_matches_central_differences(case, geometry, seed):
    """Consistent tangent == central FD of the residual (multiplicative rotation perturbations)
    in strongly deformed random states, column by column."""
    rng = np.random.default_rng(seed)
    m = case.build([GEOMETRIES[geometry]], 1, STIFF)
    deform_randomly(m, rng)
    e = 0
    res, K = element_res_tan(m, e)
    assert np.linalg.norm(res) > 1.0  # the state is strongly deformed (residual O(EA))
    h = 1e-6  # central FD: truncation ~ h^2 |R'''| ~ 1e-12 relative, round-off ~ eps |R| / h ~ 1e-10
    base = m.state()
    Kfd = np.empty_like(K)
    for k, (node, fld, comp) in enumerate(element_dof_fields(case, m, e)):
        m.set_state(base)
        perturb(m, node, fld, comp, h)
        rp = m.evaluate(tangent=False)[0][e]
        m.set_state(base)
        perturb(m, node, fld, comp, -h)
        rm = m.evaluate(tangent=False)[0][e]
        Kfd[:, k] = (rp - rm) / (2 * h)
    m.set_state(base)
    col_err = np.linalg.norm(K - Kfd, axis=0) / np.linalg.norm(Kfd, axis=0)
    # relative 1e-6 per column (issue 2): FD error is ~1e-9 here, an inconsistent term is O(1)
    assert col_err.max() <= 1e-6, f"worst column {col_err.argmax()}: rel. error {col_err.max():.2e}"


@pytest.mark.parametrize("case", ELEMENTS, ids=CASE_IDS)
def test_tangent_matches_central_differences_actin(case):
    """Same at the F-actin slenderness (EA/EI ~ 7e3 per um^2): the bending part of every column
    must still be right, not only the dominant axial one (checked on the rotation-rotation
    block, which has no position DOFs)."""
    rng = np.random.default_rng(7)
    m = case.build([np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])], 1, ACTIN)
    deform_randomly(m, rng, amp=0.05, rot_amp=0.6)
    res, K = element_res_tan(m, 0)
    h = 1e-6  # as above
    base = m.state()
    fields = element_dof_fields(case, m, 0)
    Kfd = np.empty_like(K)
    for k, (node, fld, comp) in enumerate(fields):
        m.set_state(base)
        perturb(m, node, fld, comp, h)
        rp = m.evaluate(tangent=False)[0][0]
        m.set_state(base)
        perturb(m, node, fld, comp, -h)
        rm = m.evaluate(tangent=False)[0][0]
        Kfd[:, k] = (rp - rm) / (2 * h)
    m.set_state(base)
    col_err = np.linalg.norm(K - Kfd, axis=0) / np.linalg.norm(Kfd, axis=0)
    assert col_err.max() <= 1e-6  # issue 2's 1e-6; FD error ~1e-8 at this stiffness contrast


@pytest.mark.parametrize("case", ELEMENTS, ids=CASE_IDS)
@pytest.mark.parametrize("geometry", list(GEOMETRIES))
@pytest.mark.parametrize("seed", [0, 1])
def test_residual_is_energy_gradient(case, geometry, seed):
    """Residual component k == dPi/d(dof k), central FD of the element energy, rotations
    perturbed multiplicatively (the residual is work-conjugate to spatial rotation increments)."""
    rng = np.random.default_rng(100 + seed)
    m = case.build([GEOMETRIES[geometry]], 1, STIFF)
    deform_randomly(m, rng)
    e = 0
    res = m.evaluate(tangent=False)[0][e]
    h = 1e-5  # energy FD: truncation ~ h^2 ~ 1e-10, round-off ~ eps Pi / h ~ 1e-11 relative
    base = m.state()
    g = np.empty_like(res)
    for k, (node, fld, comp) in enumerate(element_dof_fields(case, m, e)):
        m.set_state(base)
        perturb(m, node, fld, comp, h)
        ep = element_energy(m, e)
        m.set_state(base)
        perturb(m, node, fld, comp, -h)
        em = element_energy(m, e)
        g[k] = (ep - em) / (2 * h)
    m.set_state(base)
    # relative to |R|: FD error ~1e-9; a residual that is not the energy's gradient is O(1) off
    assert np.abs(g - res).max() <= 1e-6 * np.linalg.norm(res)


@pytest.mark.parametrize("case", ELEMENTS, ids=CASE_IDS)
def test_apply_increment_is_the_perturbation_the_tangent_linearises(case):
    """model.apply_increment(du) equals the explicit update (r, t additive, q <- exp(th) q) and
    K du predicts the residual change to second order (the Newton step's premise)."""
    rng = np.random.default_rng(3)
    m = case.build([CURVED], 2, STIFF)
    deform_randomly(m, rng)
    base = m.state()
    res0, kt = m.evaluate(tangent=True)
    du = rng.normal(size=m.ndof)
    # explicit update
    m2 = case.build([CURVED], 2, STIFF)
    m2.set_state(base)
    for node in range(len(m.node_q)):
        for fld in ("r", "t") if m.node_boundary[node] else ():
            d = m.node_field_dofs(node, fld)
            arr = m2.node_r if fld == "r" else m2.node_t
            arr[node] += 1e-3 * du[d]
        d = m.node_field_dofs(node, "theta")
        m2.node_q[node] = rot.quat_mul(rot.quat_from_rotvec(1e-3 * du[d]), m2.node_q[node])
    m.apply_increment(1e-3 * du)
    for a, b in zip(m.state(), m2.state()):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-14)  # same arithmetic up to round-off
    # second-order prediction: halving the step must cut the linearisation error by ~4
    errs = []
    for s in (1e-3, 5e-4):
        m.set_state(base)
        m.apply_increment(s * du)
        res1 = m.evaluate(tangent=False)[0]
        pred = res0 + s * np.einsum("eij,ej->ei", kt, du[m.elements.dofs])
        errs.append(np.linalg.norm(res1 - pred))
    assert 3.0 < errs[0] / errs[1] < 5.0  # quadratic remainder: ratio 4 (+-25 % for the cubic term)


# ------------------------------------------------------------------------------------------
# strain measures and energy against the kinematics
# ------------------------------------------------------------------------------------------

def _fd_strains(m, e, xi, h=1e-5):
    """(Lambda^T r', axial(Lambda^T Lambda')) at xi from central differences of the element's own
    position and triad fields (post.point_values), per reference arc length; and ds/dxi.
    FD error ~ h^2 ~ 1e-10 relative."""
    pv = post.point_values(m, e, xi)
    lo, hi = max(xi - h, -1.0), min(xi + h, 1.0)
    a, b = post.point_values(m, e, lo), post.point_values(m, e, hi)
    cur = m.state()
    m.set_state(m.reference)
    J = np.linalg.norm(post.point_values(m, e, hi)["position"] - post.point_values(m, e, lo)["position"]) / (hi - lo)
    m.set_state(cur)
    lam = pv["triad"]
    rp = (b["position"] - a["position"]) / (hi - lo) / J
    dlam = (b["triad"] - a["triad"]) / (hi - lo) / J
    W = lam.T @ dlam
    return lam.T @ rp, 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]]), J


@pytest.mark.parametrize("case", BEAMS, ids=lambda c: c.name)
@pytest.mark.parametrize("geometry", list(GEOMETRIES))
def test_strains_are_those_of_the_interpolated_fields(case, geometry):
    """In random deformed states the resultants are C_F (Gamma - Gamma_0), C_M (K - K_0) with
    Gamma = Lambda^T r' and skew(K) = Lambda^T Lambda' of the element's interpolated centreline
    and triad field (finite differences along the element), minus the same of the reference.
    Detects a wrong curvature measure (e.g. Psi' instead of T(Psi)^T Psi') or strain axes."""
    rng = np.random.default_rng(11)
    m = case.build([GEOMETRIES[geometry]], 1, STIFF)
    deform_randomly(m, rng, amp=0.2, rot_amp=0.8)
    for xi in (-0.8, -np.sqrt(0.6), 0.0, 0.45):
        g, k, _ = _fd_strains(m, 0, xi)
        cur = m.state()
        m.set_state(m.reference)
        g0, k0, _ = _fd_strains(m, 0, xi)
        m.set_state(cur)
        F, M = post.resultants(m, 0, xi)
        # central FD along xi: ~1e-9 relative; a wrong measure is off by O(|Psi|^2) ~ 0.1
        np.testing.assert_allclose(F, STIFF.cf * (g - g0), rtol=0, atol=1e-7 * np.abs(F).max())
        np.testing.assert_allclose(M, STIFF.cm * (k - k0), rtol=0, atol=1e-7 * np.abs(M).max())


@pytest.mark.parametrize("case", BEAMS, ids=lambda c: c.name)
@pytest.mark.parametrize("geometry", list(GEOMETRIES))
def test_energy_is_the_specified_quadrature_of_the_resultants(case, geometry):
    """Energy parts == sum_g w_g J_g (1/2 F.Gamma) over the specified force points (axial, shear)
    and moment points (torsion, bending), with F, M from post.resultants."""
    rng = np.random.default_rng(12)
    m = case.build([GEOMETRIES[geometry]], 1, STIFF)
    deform_randomly(m, rng)
    parts = dict(axial=0.0, shear=0.0, torsion=0.0, bending=0.0)
    for xs, ws, kind in (case.force_rule + ("F",), case.moment_rule + ("M",)):
        for xi, w in zip(xs, ws):
            F, M = post.resultants(m, 0, xi)
            *_, J = _fd_strains(m, 0, xi)
            if kind == "F":
                G = F / STIFF.cf
                parts["axial"] += 0.5 * w * J * F[0] * G[0]
                parts["shear"] += 0.5 * w * J * (F[1] * G[1] + F[2] * G[2])
            else:
                K = M / STIFF.cm
                parts["torsion"] += 0.5 * w * J * M[0] * K[0]
                parts["bending"] += 0.5 * w * J * (M[1] * K[1] + M[2] * K[2])
    en = post.energy(m)
    for key, val in parts.items():
        # J from a central difference of the reference curve (1e-10) is the only approximation
        np.testing.assert_allclose(en[key], val, rtol=1e-8, err_msg=key)


# ------------------------------------------------------------------------------------------
# objectivity
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("case", ELEMENTS, ids=CASE_IDS)
@pytest.mark.parametrize("geometry", list(GEOMETRIES))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rigid_rotation_of_deformed_state(case, geometry, seed):
    """A finite rigid rotation (and translation) of a deformed state leaves the energy unchanged,
    rotates the residual (force, tangent and moment parts) and rotates the tangent."""
    rng = np.random.default_rng(200 + seed)
    m = case.build([GEOMETRIES[geometry]], 2, STIFF)
    deform_randomly(m, rng)
    e0 = m.element_energies().sum(axis=1)
    res0, kt0 = m.evaluate(tangent=True)
    R = rot.rotmat_from_rotvec(random_rotation(rng))
    rigid_transform(m, R, rng.normal(size=3))
    e1 = m.element_energies().sum(axis=1)
    res1, kt1 = m.evaluate(tangent=True)
    # energy: round-off of the strains (~1e-15) times the stress, relative ~1e-13
    np.testing.assert_allclose(e1, e0, rtol=1e-11)
    B = block_rotation(case, R)
    for e in range(m.elements.n):
        scale = np.linalg.norm(res0[e])
        # residual ~ stiffness x strain: strain round-off 1e-15 x EA -> 1e-11 relative is ample
        np.testing.assert_allclose(res1[e], B @ res0[e], rtol=0, atol=1e-11 * scale)
        np.testing.assert_allclose(kt1[e], B @ kt0[e] @ B.T, rtol=0, atol=1e-11 * np.abs(kt0[e]).max())


@pytest.mark.parametrize("case", ELEMENTS, ids=CASE_IDS)
@pytest.mark.parametrize("geometry", list(GEOMETRIES))
@pytest.mark.parametrize("angle", [0.0, 1.0, 3.0])
def test_rigid_motion_of_reference_is_strain_free(case, geometry, angle):
    """A rigid translation plus a finite rotation (up to 3 rad) of the stress-free state gives
    zero energy and zero residual."""
    rng = np.random.default_rng(int(10 * angle) + len(geometry))
    m = case.build([GEOMETRIES[geometry]], 2, STIFF)
    R = rot.rotmat_from_rotvec(random_rotation(rng, angle))
    rigid_transform(m, R, rng.normal(size=3) * 2.0)
    res, _ = m.evaluate(tangent=False)
    en = m.element_energies()
    for e in range(m.elements.n):
        # round-off: strains ~1e-15 -> residual <= 1e-12 x (largest stiffness / length);
        # a unit rigid-rotation error would give O(1) x that scale
        assert np.abs(res[e]).max() <= 1e-12 * resultant_scale(m, e)
        assert np.abs(en[e]).max() <= 1e-24 * resultant_scale(m, e) * m.elements.l[e]  # strain^2


@pytest.mark.parametrize("case", ELEMENTS, ids=CASE_IDS)
@pytest.mark.parametrize("seed", [0, 1])
def test_residual_is_self_equilibrated(case, seed):
    """Consequence of invariance, for any deformed state: the element's internal forces do no
    work in a rigid virtual motion, sum f_r = 0 and sum (r x f_r + t x f_t + m_theta) = 0."""
    rng = np.random.default_rng(300 + seed)
    m = case.build([CURVED], 1, STIFF)
    deform_randomly(m, rng)
    res = m.evaluate(tangent=False)[0][0]
    F = np.zeros(3)
    Mo = np.zeros(3)
    for (fld, en), k in zip(case.layout, range(0, 3 * len(case.layout), 3)):
        node = m.elements.nodes[0][en]
        f = res[k:k + 3]
        if fld == "r":
            F += f
            Mo += np.cross(m.node_r[node], f)
        elif fld == "t":
            Mo += np.cross(m.node_t[node], f)
        else:
            Mo += f
    scale = np.linalg.norm(res)
    assert np.linalg.norm(F) <= 1e-12 * scale  # round-off of a sum of O(|R|) terms
    assert np.linalg.norm(Mo) <= 1e-11 * scale * (1 + np.nanmax(np.abs(m.node_r)))


@pytest.mark.parametrize("case", ELEMENTS, ids=CASE_IDS)
def test_tangent_symmetric_at_stress_free_state(case):
    """At a stress-free state (also rigidly rotated) the tangent is the Hessian of a
    conservative energy at zero stress, B^T C B: symmetric and positive semidefinite, of the
    element's rank (the beam: the six rigid-body modes are its whole null space)."""
    rng = np.random.default_rng(5)
    m = case.build([CURVED], 1, STIFF)
    rigid_transform(m, rot.rotmat_from_rotvec(random_rotation(rng, 2.0)), np.ones(3))
    K = m.evaluate(tangent=True)[1][0]
    nK = np.abs(K).max()
    np.testing.assert_allclose(K, K.T, rtol=0, atol=1e-12 * nK)  # complex step: exact to round-off
    w = np.linalg.eigvalsh(0.5 * (K + K.T))
    assert w.min() >= -1e-10 * nK  # no negative stiffness in the stress-free state
    zero = np.sum(np.abs(w) <= 1e-9 * nK)
    want = K.shape[0] - case.stress_free_rank
    assert zero == want, f"{zero} zero modes, want {want}: {np.sort(np.abs(w))[want - 2:want + 2] / nK}"


def rigid_modes(case, model, e):
    """The element's six infinitesimal rigid motions as local DOF vectors (from the layout):
    translation a: dr = a; rotation w: dr = w x r, dt = w x t, dtheta = w."""
    modes = []
    for kind, a in [("move", v) for v in np.eye(3)] + [("turn", v) for v in np.eye(3)]:
        u = []
        for node, fld, comp in element_dof_fields(case, model, e)[::3]:
            if kind == "move":
                u.append(a if fld == "r" else np.zeros(3))
            else:
                u.append({"r": np.cross(a, model.node_r[node]), "t": np.cross(a, model.node_t[node]), "theta": a}[fld])
        modes.append((kind, a, np.concatenate(u)))
    return modes


@pytest.mark.parametrize("case", ELEMENTS, ids=CASE_IDS)
@pytest.mark.parametrize("geometry", list(GEOMETRIES))
@pytest.mark.parametrize("seed", [0, 1])
def test_rigid_body_modes_of_the_tangent(case, geometry, seed):
    """In a deformed (stressed) state the tangent maps a rigid translation to zero and a rigid
    rotation w to the rotated residual, K u_w = blockdiag(skew w) R (the derivative of
    objectivity, R(rigidly moved state) = rotated R); in the stress-free state both are zero."""
    rng = np.random.default_rng(400 + seed)
    m = case.build([GEOMETRIES[geometry]], 1, STIFF)
    for deformed in (False, True):
        if deformed:
            deform_randomly(m, rng)
        res, K = element_res_tan(m, 0)
        assert (np.linalg.norm(res) > 1.0) == deformed  # stress-free, then strongly deformed
        for kind, a, u in rigid_modes(case, m, 0):
            want = np.zeros_like(res) if kind == "move" else np.cross(a, res.reshape(-1, 3)).ravel()
            # round-off of K u, sums of ndof terms of size |K| |u|; a missing or wrong geometric
            # term leaves an O(|R|) ~ O(|K| |u|) error
            np.testing.assert_allclose(K @ u, want, rtol=0, atol=1e-12 * np.abs(K).max() * np.abs(u).max() * len(u),
                                       err_msg=f"{kind} {a}, deformed={deformed}")


# ------------------------------------------------------------------------------------------
# patch tests (exact kinematics)
# ------------------------------------------------------------------------------------------

def straight_model(case, n=3, L=1.5, direction=(0.36, 0.48, 0.8), stiff=STIFF):
    d = np.asarray(direction, float)
    d /= np.linalg.norm(d)
    X0 = np.array([0.2, -0.1, 0.4])
    return case.build([np.array([X0, X0 + L * d])], n, stiff), X0, d, L


def node_arclengths(m):
    """Reference arc length of every node of filament 0 (straight: distance from the start)."""
    r0, _, _ = m.reference
    s = np.empty(len(m.node_q))
    start = r0[m.elements.nodes[0, 0]]
    for e in range(m.elements.n):
        a, b, c = m.elements.nodes[e]
        s0 = m.filaments[0].s_start[e]
        s[a], s[b], s[c] = s0, s0 + m.elements.l[e], s0 + 0.5 * m.elements.l[e]
    return s, start


def sample_points(m):
    """(element, xi) at the ends, the Lobatto/Gauss points and a few odd interior points."""
    xis = [-1.0, -np.sqrt(0.6), -0.37, 0.0, 0.21, np.sqrt(0.6), 1.0]
    return [(e, xi) for e in range(m.elements.n) for xi in xis]


@pytest.mark.parametrize("case", BEAMS, ids=lambda c: c.name)
@pytest.mark.parametrize("eps", [1e-3, 0.2, -0.15])
def test_patch_uniform_stretch(case, eps):
    """r = X0 + (1 + eps) s d, t = (1 + eps) d, triads unchanged: N = EA eps, Q = 0, M = 0
    everywhere, energy EA eps^2 L / 2, zero residual at interior nodes, end forces -+EA eps d."""
    m, X0, d, L = straight_model(case)
    s, start = node_arclengths(m)
    b = m.node_boundary
    m.node_r[b] = start + (1 + eps) * s[b, None] * d
    m.node_t[b] = (1 + eps) * d
    EA = STIFF.EA
    for e, xi in sample_points(m):
        F, M = post.resultants(m, e, xi)
        # exact kinematics: only round-off, ~1e-15 x EA (and x EI for M)
        np.testing.assert_allclose(F, [EA * eps, 0, 0], rtol=1e-12, atol=1e-12 * EA)
        np.testing.assert_allclose(M, 0.0, atol=1e-12 * EA)
    en = post.energy(m)
    np.testing.assert_allclose(en["axial"], 0.5 * EA * eps ** 2 * L, rtol=1e-10)  # exact quadrature
    assert en["total"] - en["axial"] <= 1e-12 * en["axial"]
    res = _global_residual(m)
    _check_end_loads(m, res, force=EA * eps * d, moment=np.zeros(3), scale=EA * abs(eps))


@pytest.mark.parametrize("case", [c for c in BEAMS if c.has_shear], ids=lambda c: c.name)
def test_patch_uniform_shear(case):
    """r' = g1 + gamma g2 with the triads unchanged: Q2 = GA2 gamma exactly, other strains zero."""
    m, X0, d, L = straight_model(case)
    s, start = node_arclengths(m)
    b = m.node_boundary
    g2 = rot.rotmat_from_quat(m.node_q[0])[:, 1]
    gamma = 0.07
    m.node_r[b] = start + s[b, None] * (d + gamma * g2)
    m.node_t[b] = d + gamma * g2
    for e, xi in sample_points(m):
        F, M = post.resultants(m, e, xi)
        np.testing.assert_allclose(F, [0, STIFF.GA2 * gamma, 0], atol=1e-12 * STIFF.EA)  # round-off
        np.testing.assert_allclose(M, 0.0, atol=1e-12 * STIFF.EA)
    np.testing.assert_allclose(post.energy(m)["shear"], 0.5 * STIFF.GA2 * gamma ** 2 * L, rtol=1e-10)


def _curvature_state(m, K, start, d):
    """Exact state of constant material curvature vector K (triad Lambda(s) = Lambda0 exp(s K),
    centreline r' = g1: a helix, or a circle, or a straight twisted rod)."""
    s, _ = node_arclengths(m)
    L0 = rot.rotmat_from_quat(m.reference[2][0])
    k = np.linalg.norm(K)
    n = K / k
    e1 = np.array([1.0, 0.0, 0.0])
    for i in range(len(m.node_q)):
        m.node_q[i] = rot.quat_mul(m.reference[2][i], rot.quat_from_rotvec(s[i] * K))
        if m.node_boundary[i]:
            si = s[i]
            # integral of exp(s K) e1 ds (Rodrigues about n)
            loc = (si * n[0] * n + np.sin(k * si) / k * (e1 - n[0] * n)
                   + (1 - np.cos(k * si)) / k * np.cross(n, e1))
            m.node_r[i] = start + L0 @ loc
            m.node_t[i] = rot.rotmat_from_quat(m.node_q[i])[:, 0]


@pytest.mark.parametrize("case", BEAMS, ids=lambda c: c.name)
@pytest.mark.parametrize("K", [(0.9, 0.0, 0.0), (0.0, 1.1, 0.0), (0.0, 0.0, -1.3), (0.5, -0.7, 0.6)],
                         ids=["twist", "bend2", "bend3", "helix"])
def test_patch_constant_curvature(case, K):
    """Uniform twist T = G Ip tau and constant curvature M = EI kappa (and any combination):
    the moment is exact at every point, the energy is exact, and the force strains vanish at
    the nodes (where the Hermite centreline is exact).  (Here the interpolated rotation vector
    keeps a fixed axis, so T(psi) drops out; test_strains_are_those_of_the_interpolated_fields
    checks the general case.)"""
    if not case.has_torsion and K[0] != 0.0:
        pytest.skip("no torsion in this element")
    K = np.asarray(K, float)
    m, X0, d, L = straight_model(case, direction=(1.0, 0.0, 0.0))
    _, start = node_arclengths(m)
    _curvature_state(m, K, start, d)
    cm = STIFF.cm
    for e, xi in sample_points(m):
        F, M = post.resultants(m, e, xi)
        np.testing.assert_allclose(M, cm * K, rtol=1e-12, atol=1e-13 * cm.max())  # round-off
        if abs(xi) == 1.0:
            np.testing.assert_allclose(F, 0.0, atol=1e-12 * STIFF.EA)  # nodes are exact
    en = post.energy(m)
    np.testing.assert_allclose(en["torsion"], 0.5 * cm[0] * K[0] ** 2 * L, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(en["bending"], 0.5 * (cm[1] * K[1] ** 2 + cm[2] * K[2] ** 2) * L,
                               rtol=1e-10, atol=1e-14)
    if K[1] == K[2] == 0.0:  # pure twist: the centreline stays straight, the state is exact
        assert en["axial"] + en["shear"] <= 1e-20
        res = _global_residual(m)
        g1 = rot.rotmat_from_quat(m.reference[2][0])[:, 0]
        _check_end_loads(m, res, force=np.zeros(3), moment=cm[0] * K[0] * g1, scale=cm[0] * K[0])


def _global_residual(m):
    res = m.evaluate(tangent=False)[0]
    out = np.zeros(m.ndof)
    np.add.at(out, m.elements.dofs.ravel(), res.ravel())
    return out


def _check_end_loads(m, res, force, moment, scale):
    """Interior DOFs in equilibrium; the last node carries (force, moment), the first their
    negatives; tangent DOFs carry nothing (uniform states)."""
    nodes = m.elements.nodes
    first, last = nodes[0, 0], nodes[-1, 1]
    tol = 1e-10 * max(scale, 1e-300)  # round-off of a sum of O(EA) terms, relative to the load
    for node in range(len(m.node_q)):
        for fld in ("r", "theta", "t") if m.node_boundary[node] else ("theta",):
            v = res[m.node_field_dofs(node, fld)]
            want = np.zeros(3)
            if node in (first, last):
                sign = 1.0 if node == last else -1.0
                want = sign * {"r": force, "theta": moment, "t": np.zeros(3)}[fld]
            np.testing.assert_allclose(v, want, rtol=0, atol=tol, err_msg=f"node {node} {fld}")


def test_increment_kernel_equals_the_array_version():
    """``model._increment_kernel`` (tuples, one pass, run on every Newton update) gives the digits
    of the numpy version it replaced: r += du_r, t += du_t on end nodes, q <- exp(th) q / |.| with
    ``_rotations``' array functions, in both branches of the exp map (series below |th|^2 = 1e-2)."""
    from numba import njit

    from beamfem import model as bm

    @njit
    def array_rotate(node_q, th):  # the kernel before it was written in tuples
        for i in range(node_q.shape[0]):
            p = rot.quat_mul(rot.quat_from_rotvec(th[i]), node_q[i])
            node_q[i] = p / np.sqrt(p[0] ** 2 + p[1] ** 2 + p[2] ** 2 + p[3] ** 2)
    rng = np.random.default_rng(7)
    n = 200
    boundary = rng.random(n) < 0.5
    per_node = np.where(boundary, 9, 3)
    node_dof = np.concatenate([[0], np.cumsum(per_node)[:-1]]).astype(np.int64)
    r, t = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    du = rng.normal(size=int(per_node.sum()))
    du[rng.random(du.size) < 0.5] *= 1e-3
    want = [r.copy(), t.copy(), q.copy()]
    b = np.nonzero(boundary)[0]
    d = node_dof[b]
    want[0][b] += du[d[:, None] + np.arange(3)]
    want[1][b] += du[d[:, None] + 6 + np.arange(3)]
    array_rotate(want[2], du[(node_dof + np.where(boundary, 3, 0))[:, None] + np.arange(3)])
    got = [r.copy(), t.copy(), q.copy()]
    bm._increment_kernel(*got, boundary, node_dof, du)
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g, w)


# ------------------------------------------------------------------------------------------
# linker patch tests (exact states of its kinematics: one integration point, rigid joints)
# ------------------------------------------------------------------------------------------

def _move_filament(m, f, R=np.eye(3), about=np.zeros(3), shift=np.zeros(3)):
    """Rigid motion of filament f: r <- about + R (r - about) + shift, t <- R t, q <- quat(R) q."""
    nodes = np.unique(m.elements.nodes[m.filaments[f].elements])
    b = nodes[m.node_boundary[nodes]]
    m.node_r[b] = about + (m.node_r[b] - about) @ R.T + shift
    m.node_t[b] = m.node_t[b] @ R.T
    qR = rot.quat_from_rotmat(R)
    for i in nodes:
        m.node_q[i] = rot.quat_mul(qR, m.node_q[i])


def _linker_frame(pair):
    """Spot positions, reference length and the linker's birth triad (columns g1 along it)."""
    links = pair.links
    (ea, eb), (xa, xb) = links.elem[0], links.xi[0]
    pa, pb = links.spot(ea, xa)[0], links.spot(eb, xb)[0]
    L0 = float(links.L0[0])
    return pa, pb, L0, rot.rotmat_from_quat(rot.quat_mul(links.spot(ea, xa)[1], links.Q[0, 0]))


def _check_linker_state(pair, F_want, M_want, energy_want):
    F, M = pair.links.stresses(pair.links.strains())
    s = pair.links.stiffness
    scale = max(s.cf.max(), s.cm.max() / pair.links.L0[0] ** 2)
    # exact kinematics: only round-off of the spot states, ~1e-15 x the stiffness
    np.testing.assert_allclose(F[0], F_want, rtol=1e-11, atol=1e-12 * scale)
    np.testing.assert_allclose(M[0], M_want, rtol=1e-11, atol=1e-12 * scale * pair.links.L0[0])
    np.testing.assert_allclose(pair.element_energies()[0, 0], energy_want, rtol=1e-10)


@pytest.mark.parametrize("eps", [1e-3, 0.2, -0.15])
def test_linker_patch_stretch(eps):
    """Filament B moved rigidly along the linker by eps L0: N = EA eps, Q = M = 0, U = EA eps^2 L0 / 2."""
    pair = linked_pair([STRAIGHT], 2, STIFF)
    pa, pb, L0, frame = _linker_frame(pair)
    _move_filament(pair.model, 1, shift=eps * (pb - pa))
    EA = STIFF.EA
    _check_linker_state(pair, [EA * eps, 0, 0], np.zeros(3), 0.5 * EA * eps ** 2 * L0)


@pytest.mark.parametrize("axis", [0, 1, 2], ids=["twist", "bend2", "bend3"])
@pytest.mark.parametrize("phi", [1e-3, 0.7, -1.4])
def test_linker_patch_uniform_rotation(axis, phi):
    """Filaments A and B turned rigidly about their spots by -phi/2 and +phi/2 about the linker's
    axis g_k: Psi = phi E_k, Gamma = 0 (R(Psi/2)^T rho = E1 exactly), M = C_M phi E_k / L0,
    U = C_M,k phi^2 / (2 L0): uniform twist (k = 1) and constant bending (k = 2, 3)."""
    pair = linked_pair([STRAIGHT], 2, STIFF)
    pa, pb, L0, frame = _linker_frame(pair)
    g = frame[:, axis]
    _move_filament(pair.model, 0, rot.rotmat_from_rotvec(-0.5 * phi * g), about=pa)
    _move_filament(pair.model, 1, rot.rotmat_from_rotvec(0.5 * phi * g), about=pb)
    c = STIFF.cm[axis]
    M = np.zeros(3)
    M[axis] = c * phi / L0
    _check_linker_state(pair, np.zeros(3), M, 0.5 * c * phi ** 2 / L0)


def test_reference_length_of_short_straight_elements_far_from_the_origin():
    """``hsr.hermite_length`` of straight elements of 0.02-0.03 um (the crosslink nodes' shortest)
    placed 5 um from the origin, their nodes and unit tangents in round-off: the fixed point
    oscillates at the positions' round-off (~1e-15 um), above 1e-14 of the chord; it is accepted
    there and the length is the chord to 1e-12."""
    from beamfem.elements.hsr import hermite_length
    rng = np.random.default_rng(5)
    for _ in range(2000):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        p0 = rng.uniform(-5.0, 5.0, 3)
        s0, c = rng.uniform(0.0, 4.0), rng.uniform(0.02, 0.03)
        x = np.concatenate([p0 + s0 * d, d, p0 + (s0 + c) * d, d])
        assert abs(hermite_length(x) - c) <= 1e-12

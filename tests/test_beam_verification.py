"""Structural verification of the beam core against exact solutions (issue 2, "Verification").

Cantilever section as in ``benchmarks/opensees_cantilever.py``: L = 1, E = 1e8, A = 1,
I = 1e-8 (EI = 1), G = E/2.6, Ip = 2e-8; the exact reference is the extensible, shearable
Reissner solution with the same EA and GA (``beamfem.exact``, solve_bvp to 1e-10), so the
comparison measures discretisation error only.  F-actin section: the paper's E = 1e9, nu = 0.3,
A = 1.9e-7, I = 2.85e-11, Ip = 5.7e-11, L = 4 um, 4 elements.

Every static solve uses scipy's SuperLU (``make_solver("superlu")``): the answers do not depend on
the backend, and the "auto" chain's backend probing costs seconds per problem.
"""
import numpy as np
import pytest
from scipy.optimize import brentq

from beamfem import exact, post
from beamfem.linsolve import make_solver
from beamfem.loads import PointLoad, support_mask
from beamfem.model import BeamModel, Stiffness
from beamfem.static import StaticProblem, solve_static

# cantilever of benchmarks/opensees_cantilever.py
L = 1.0
E = 1e8
G = E / 2.6
SECTION = Stiffness.from_material(E, G, 1.0, 1e-8, 1e-8, 2e-8)
EI = SECTION.EI3

# F-actin (paper :321-323)
ACTIN_L = 4.0
ACTIN = Stiffness.from_material(1e9, 1e9 / 2.6, 1.9e-7, 2.85e-11, 2.85e-11, 5.7e-11)


def solver():
    return make_solver("superlu", check_tol=1e-6)


def beam(n, stiff=SECTION, length=L):
    return BeamModel.from_polylines([np.array([[0.0, 0.0, 0.0], [length, 0.0, 0.0]])], n, stiff)


def cantilever_problem(n, force=None, moment=None, stiff=SECTION, length=L, s_load=None):
    m = beam(n, stiff, length)
    s_load = length if s_load is None else s_load
    loads = [PointLoad.at(m, 0, s_load, force=force, moment=moment)]
    fixed = support_mask(m, [(0, 0.0, "clamped")])
    return StaticProblem(m, loads, fixed, solver=solver())


def at(m, s, key="position"):
    e, xi = m.locate(0, s)
    return post.point_values(m, e, xi)[key]


def tip_error(n, alpha, steps=10):
    """Relative tip-position error |r_tip - exact| / |exact tip displacement| at PL^2/EI = alpha,
    the rotation error |theta - exact| / |exact theta|, and the solve_static step records."""
    P = alpha * EI / L ** 2
    p = cantilever_problem(n, force=[0.0, P, 0.0])
    rec = solve_static(p, steps=steps)
    ref = exact.cantilever_tip_load(P, L, EI, EA=SECTION.EA, GA=SECTION.GA2)
    tip = at(p.model, L)
    err = np.linalg.norm(tip - [ref.x_tip, ref.y_tip, 0.0]) / np.linalg.norm(ref.tip_displacement)
    rv = at(p.model, L, "rotation")
    th_err = np.linalg.norm(rv - [0.0, 0.0, ref.theta_tip]) / abs(ref.theta_tip)
    return err, th_err, rec, p


def resultant(m, vec):
    """Force and moment (about the origin) of a generalised nodal force vector (ndof,).

    A nodal generalised force acts on r (force), theta (moment) and t (conjugate of the
    tangent): its moment is r x f_r + m_theta + t x f_t, the virtual work of a rigid rotation
    (dr = w x r, dtheta = w, dt = w x t).
    """
    F = np.zeros(3)
    M = np.zeros(3)
    for node in range(len(m.node_q)):
        if m.node_boundary[node]:
            fr = vec[m.node_field_dofs(node, "r")]
            ft = vec[m.node_field_dofs(node, "t")]
            F += fr
            M += np.cross(m.node_r[node], fr) + np.cross(m.node_t[node], ft)
        M += vec[m.node_field_dofs(node, "theta")]
    return F, M


def check_reactions(p, applied, force_scale, length):
    """Support reactions balance the applied loads [(current load point, force, moment)].

    reactions() is R = f_int - f_ext at the fixed DOFs; as f_int does no work in a rigid motion,
    reactions + (residual left at the free DOFs) + applied = 0 is an identity (checked to
    round-off, 1e-10 of the load), and Newton's leftover residual must be small (1e-6 of the load:
    its tolerance is 1e-8 relative, accepted up to 1e4 x that at the round-off floor eps EA).
    """
    m = p.model
    F_r, M_r = resultant(m, p.reactions())
    R, _ = p.evaluate(False)
    R[p.fixed] = 0.0
    F_f, M_f = resultant(m, R)
    F_a = sum(f for _, f, _ in applied)
    M_a = sum(np.cross(x, f) + mo for x, f, mo in applied)
    assert np.linalg.norm(F_r + F_f + F_a) <= 1e-10 * force_scale
    assert np.linalg.norm(M_r + M_f + M_a) <= 1e-10 * force_scale * length
    assert np.linalg.norm(F_r + F_a) <= 1e-6 * force_scale, (F_r, F_a)
    assert np.linalg.norm(M_r + M_a) <= 1e-6 * force_scale * length, (M_r, M_a)


# ------------------------------------------------------------------------------------------
# large deflection
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("alpha, n", [(1.0, 4), (10.0, 8)])
def test_large_deflection_tip_load(alpha, n):
    """Dead tip load PL^2/EI = 1 with 4 elements and 10 with 8, 10 equal load steps: tip within
    1e-3 of the exact tip displacement (issue 2 target), tip rotation too; reactions balance."""
    err, th_err, rec, p = tip_error(n, alpha)
    print(f"\nPL^2/EI = {alpha:g}, {n} elements: tip error {err:.2e}, rotation error {th_err:.2e}, "
          f"Newton iterations {[r['iterations'] for r in rec]}")
    assert len(rec) == 10 and rec[-1]["load_factor"] == 1.0
    assert err <= 1e-3  # issue 2 target (measured 2.1e-5 and 3.2e-5)
    assert th_err <= 1e-3  # same budget for the rotation (measured ~1e-5)
    # reactions: force -P e_y and moment -(r_tip x P e_y) in the deformed configuration
    P = alpha * EI / L ** 2
    check_reactions(p, [(at(p.model, L), np.array([0.0, P, 0.0]), np.zeros(3))], P, L)


@pytest.mark.parametrize("n", [4, 8])
def test_roll_up_full_circle(n):
    """End moment M = 2 pi EI / L in 10 equal steps rolls the cantilever into a full circle of
    radius L / (2 pi): tip back at the root with tangent +x and rotation 2 pi (= identity);
    bending energy M^2 L / (2 EI); shape between the nodes close to the circle."""
    Mz = 2.0 * np.pi * EI / L
    p = cantilever_problem(n, moment=[0.0, 0.0, Mz])
    rec = solve_static(p, steps=10)
    m = p.model
    tip = at(m, L)
    t_tip = at(m, L, "tangent")
    rv = at(m, L, "rotation")
    print(f"\nroll-up, {n} elements: |tip| = {np.linalg.norm(tip):.2e}, Newton iterations "
          f"{[r['iterations'] for r in rec]}, substeps {[r['substeps'] for r in rec]}")
    # constant curvature is exact at the nodes (patch test), so only Newton's tolerance remains
    assert np.linalg.norm(tip) <= 1e-8 * L
    np.testing.assert_allclose(t_tip, [1.0, 0.0, 0.0], atol=1e-8)
    assert np.linalg.norm(rv) <= 1e-8  # 2 pi about z is the identity rotation
    en = post.energy(m)
    np.testing.assert_allclose(en["bending"], 0.5 * Mz ** 2 * L / EI, rtol=1e-8)
    assert en["total"] - en["bending"] <= 1e-8 * en["total"]  # no spurious stretching/shear
    # between nodes the cubic Hermite curve only approximates the circle: error ~ 0.5 (1/n)^4
    s = np.linspace(0.0, L, 4 * n + 1)
    xe, ye, _ = exact.cantilever_end_moment(Mz, L, EI, s=s)
    pos = np.array([at(m, si) for si in s])
    shape_err = np.abs(pos - np.column_stack([xe, ye, 0 * s])).max() / L
    print(f"  shape error {shape_err:.2e} L")
    # measured 1.9e-3 (n = 4) and 1.5e-4 (n = 8), 4th order in 1/n; bound 1.5 x measured
    assert shape_err <= {4: 3e-3, 8: 2.3e-4}[n]


# Newton robustness: issue 2 asks for convergence in 10 *equal* load steps.  solve_static reports
# the 10 requested load levels and halves a failing increment internally (NewtonSettings.max_iter
# = 25 iterations).  With EA/EI = 1e8, Newton's residual oscillates by 1e2-1e4 between iterations
# before converging quadratically, so some cases need internal cuts; which ones depends on
# round-off (the linear solver), so the bound is on the number of sub-steps, not on their absence.
# Measured: PL^2/EI = 10 with 8 elements 11 sub-steps; roll-up with 4: 10-11, with 8: 10,
# with 16: 20 (every step halved once).


@pytest.mark.parametrize("problem, n", [("tip10", 8), ("rollup", 4), ("rollup", 8), ("rollup", 16)])
def test_newton_converges_at_10_equal_load_levels(problem, n):
    if problem == "tip10":
        p = cantilever_problem(n, force=[0.0, 10.0 * EI / L ** 2, 0.0])
    else:
        p = cantilever_problem(n, moment=[0.0, 0.0, 2.0 * np.pi * EI / L])
    rec = solve_static(p, steps=10)
    subs = [r["substeps"] for r in rec]
    print(f"\n{problem}, {n} elements: iterations {[r['iterations'] for r in rec]}, sub-steps {subs}")
    assert [r["load_factor"] for r in rec] == pytest.approx([k / 10 for k in range(1, 11)])
    # at most one halving per step on average, and never more than two levels in one step
    assert sum(subs) <= 20 and max(subs) <= 4


def test_rollup_with_8_elements_needs_no_cut():
    """The one case measured to converge in 10 equal steps without any internal cut."""
    rec = solve_static(cantilever_problem(8, moment=[0.0, 0.0, 2.0 * np.pi * EI / L]), steps=10)
    assert [r["substeps"] for r in rec] == [1] * 10


# ------------------------------------------------------------------------------------------
# mesh refinement
# ------------------------------------------------------------------------------------------

def test_mesh_refinement_order():
    """Tip error at PL^2/EI = 1 against 2, 4, 8 elements decreases at an observed order >= 2.
    Measured: errors 3.2e-4, 2.1e-5, 1.3e-6, orders 3.95, 3.99 (cubic Hermite: 4)."""
    errs = [tip_error(n, 1.0)[0] for n in (2, 4, 8)]
    orders = [np.log2(errs[i] / errs[i + 1]) for i in range(2)]
    print(f"\nmesh refinement PL^2/EI = 1: errors {['%.3e' % e for e in errs]}, "
          f"observed orders {['%.2f' % o for o in orders]}")
    # the finest error (1e-6) is still 100x above the reference's and Newton's accuracy
    assert min(orders) >= 2.0


# ------------------------------------------------------------------------------------------
# buckling
# ------------------------------------------------------------------------------------------

def _column(support, n):
    """Straight column loaded by a unit axial compression at s = L; fixed DOFs per support."""
    m = beam(n)
    loads = [PointLoad.at(m, 0, L, force=[-1.0, 0.0, 0.0])]
    if support == "clamped-free":
        fixed = support_mask(m, [(0, 0.0, "clamped")])
    else:  # pinned at s = 0, roller (y, z) at s = L; the axial twist fixed at s = 0
        from beamfem.loads import node_at
        fixed = support_mask(m, [(0, 0.0, "pinned")])
        n0, n1 = node_at(m, 0, 0.0), node_at(m, 0, L)
        fixed[m.node_field_dofs(n0, "theta")[0]] = True
        fixed[m.node_field_dofs(n1, "r")[1:]] = True
    return m, loads, fixed


def _lowest_eigenvalue(support, n, P):
    """Lowest eigenvalue of the reduced tangent (symmetric at equilibrium) in the straight,
    axially compressed equilibrium under load P."""
    m, loads, fixed = _column(support, n)
    loads[0].force[:] = [-P, 0.0, 0.0]
    p = StaticProblem(m, loads, fixed, solver=solver())
    solve_static(p, steps=1)
    _, K = p.evaluate(True)
    free = ~fixed
    Kr = K.toarray()[np.ix_(free, free)]
    return np.linalg.eigvalsh(0.5 * (Kr + Kr.T))[0]


@pytest.mark.parametrize("support", ["clamped-free", "pinned-pinned"])
def test_euler_buckling(support):
    """Critical load = where the reduced tangent in the straight compressed state loses
    positive definiteness, found by bisection; within 1 % of pi^2 EI / (K L)^2."""
    n = 8
    Pcr = exact.euler_buckling_load(L, EI, support)
    lo, hi = 0.5 * Pcr, 1.5 * Pcr
    assert _lowest_eigenvalue(support, n, lo) > 0 > _lowest_eigenvalue(support, n, hi)
    # sign change of the lowest eigenvalue, bracketed (Brent = safeguarded bisection) to 1e-7
    P_fe = brentq(lambda P: _lowest_eigenvalue(support, n, P), lo, hi, xtol=1e-7 * Pcr)
    rel = P_fe / Pcr - 1.0
    print(f"\nbuckling {support}, {n} elements: P_fe = {P_fe:.6f}, exact {Pcr:.6f}, rel. error {rel:.2e}")
    assert abs(rel) <= 0.01  # issue 2 tolerance (shear correction P/GA ~ 1e-7 is negligible)


# ------------------------------------------------------------------------------------------
# F-actin slenderness: small loads against linear closed forms
# ------------------------------------------------------------------------------------------

ACTIN_EI = ACTIN.EI3
ACTIN_P = 1e-3 * ACTIN_EI / ACTIN_L ** 2  # PL^2/EI = 1e-3: geometric nonlinearity ~1e-7 relative


@pytest.mark.parametrize("a", [ACTIN_L, 1.3], ids=["tip", "interior"])
def test_actin_transverse_point_load(a):
    """Transverse point load at s = a (tip, or inside element 2) on the 4-element F-actin
    cantilever: displacement at the tip and at the load point within 1 % of Euler-Bernoulli
    (a shear- or membrane-locking element is orders of magnitude too stiff here); reactions
    balance the load."""
    P = ACTIN_P
    p = cantilever_problem(4, force=[0.0, P, 0.0], stiff=ACTIN, length=ACTIN_L, s_load=a)
    solve_static(p, steps=1)
    m = p.model
    errs = {}
    for s in {a, ACTIN_L}:
        v_fe = at(m, s, "displacement")
        v_eb, _ = exact.euler_bernoulli_cantilever(ACTIN_L, ACTIN_EI, a, P, s)
        errs[s] = abs(v_fe[1] / v_eb - 1.0)
        assert abs(v_fe[2]) <= 1e-9 * abs(v_eb)  # planar: nothing out of the load plane
    print(f"\nF-actin load at s = {a}: relative errors vs Euler-Bernoulli {errs}")
    for s, err in errs.items():
        assert err <= 0.01, f"s = {s}: {err:.2e}"  # issue 2 tolerance
    check_reactions(p, [(at(m, a), np.array([0.0, P, 0.0]), np.zeros(3))], P, ACTIN_L)


def test_node_at_a_point_moment_is_exact():
    """A point moment M inside a cantilever (s = a) bends it with a jump of curvature there,
    which the cubic centreline of one element cannot carry: with a node at a (element boundaries
    given to ``from_polylines``) two elements reproduce Euler-Bernoulli, v = M s^2 / 2EI before a
    and M a (s - a/2) / EI after it, to the geometric nonlinearity (M L / EI = 1e-3: ~1e-7
    relative); four equal elements, the moment inside the second, are 1 % off at the load point.
    This is why crosslinks, which pass moments, get nodes (``equilibrate.crosslink_nodes``)."""
    a = 1.3
    M = 1e-3 * ACTIN_EI / ACTIN_L

    def errors(stations, n):
        m = BeamModel.from_polylines([np.array([[0.0, 0.0, 0.0], [ACTIN_L, 0.0, 0.0]])], n, ACTIN, stations)
        p = StaticProblem(m, [PointLoad.at(m, 0, a, moment=[0.0, 0.0, M])], support_mask(m, [(0, 0.0, "clamped")]),
                          solver=solver())
        solve_static(p, steps=1)
        out = []
        for s in (0.7, a, 3.0, ACTIN_L):
            v_eb = M * s * s / (2 * ACTIN_EI) if s <= a else M * a * (s - a / 2) / ACTIN_EI
            out.append(abs(at(m, s, "displacement")[1] / v_eb - 1.0))
        return np.array(out)
    at_node = errors([np.array([0.0, a, ACTIN_L])], 2)
    assert at_node.max() <= 1e-6, at_node
    assert errors(None, 4)[1] >= 5e-3  # the moment inside an element


def test_actin_torsional_stiffness():
    """Small end torque about the axis: T / phi_tip = G Ip / L (uniform twist is exact)."""
    T = 1e-3 * ACTIN.GIp / ACTIN_L
    p = cantilever_problem(4, moment=[T, 0.0, 0.0], stiff=ACTIN, length=ACTIN_L)
    solve_static(p, steps=1)
    phi = at(p.model, ACTIN_L, "rotation")
    k = T / phi[0]
    print(f"\ntorsional stiffness {k:.8g}, exact {exact.torsional_stiffness(ACTIN.GIp, ACTIN_L):.8g}")
    # uniform twist is exact in the element: only Newton's tolerance (1e-8) remains, so 1e-6 is
    # generous (issue 2 asks 1 %; a 1e-6 miss would already be a defect here)
    np.testing.assert_allclose(k, exact.torsional_stiffness(ACTIN.GIp, ACTIN_L), rtol=1e-6)
    np.testing.assert_allclose(phi[1:], 0.0, atol=1e-12 * phi[0])
    np.testing.assert_allclose(at(p.model, ACTIN_L, "displacement"), 0.0, atol=1e-12 * ACTIN_L)


def test_actin_axial_stiffness():
    """Small axial tip force: F / u_tip = EA / L (uniform stretch is exact in the element)."""
    F = 1e-3 * ACTIN.EA
    p = cantilever_problem(4, force=[F, 0.0, 0.0], stiff=ACTIN, length=ACTIN_L)
    solve_static(p, steps=1)
    u = at(p.model, ACTIN_L, "displacement")
    k = F / u[0]
    print(f"\naxial stiffness {k:.8g}, exact {exact.axial_stiffness(ACTIN.EA, ACTIN_L):.8g}")
    # uniform stretch is exact in the element: as for torsion, 1e-6 (issue 2 asks 1 %).
    # Fails at c7e0a92: k = 24/23 EA/L because "clamped" also fixes the nodal tangent t (its
    # length is the axial strain at the clamp), see test_clamped_support_leaves_axial_strain_free
    np.testing.assert_allclose(k, exact.axial_stiffness(ACTIN.EA, ACTIN_L), rtol=1e-6)
    np.testing.assert_allclose(u[1:], 0.0, atol=1e-12 * u[0])


@pytest.mark.parametrize("n", [1, 4])
def test_clamped_support_leaves_axial_strain_free(n):
    """A clamp fixes position and rotation (issue 2: "supports fixing the position, or position
    and rotation"); the tangent vector's length is the axial strain and its tilt against the triad
    the shear strain at the support, which must stay free: under an axial end force N = F at the
    clamp as everywhere else.  Fails at c7e0a92: support_mask("clamped") fixes t as well, so
    N(clamp) = 0 and the bar is stiffer by 1 / (1 - 1/(6 n)) (Lobatto weight of the root point)."""
    F = 1e-3 * ACTIN.EA
    p = cantilever_problem(n, force=[F, 0.0, 0.0], stiff=ACTIN, length=ACTIN_L)
    solve_static(p, steps=1)
    N_root = post.resultants(p.model, 0, -1.0)[0][0]
    N_mid = post.resultants(p.model, 0, 0.0)[0][0]
    print(f"\n{n} elements: N at the clamp {N_root / F:.6f} F, at the first element centre {N_mid / F:.6f} F")
    np.testing.assert_allclose(N_mid, F, rtol=1e-6)  # away from the clamp: exact (Newton's 1e-8)
    np.testing.assert_allclose(N_root, F, rtol=1e-6)  # the same at the clamp

"""numba kernels of rigid-jointed linker beams between binding spots inside HSR elements.

A doubly bound linker is a 2-node Simo-Reissner beam (4C ``beam3rline2rigid``) between spot a (on
element A at xi_a) and spot b (element B, xi_b).  Its end triads are the spot triads times relative
rotations ``Q_a, Q_b`` frozen at birth (rigid joints): ``Lambda_La = Lambda_a Q_a``.  With
``d = p_b + shift - p_a`` (shift: the periodic image fixed at birth), ``Psi = log(Lambda_La^T
Lambda_Lb)``, ``rho = Lambda_La^T d / L0`` and one integration point at the middle:

* ``Gamma = R(Psi/2)^T rho - E1``, ``K = Psi / L0`` (exact for the linear rotation interpolation),
* ``U = L0/2 (Gamma.C_F Gamma + K.C_M K)``, stress-free at birth by construction.

Spot loads (gradient of U with respect to spot positions and *spatial* spot rotations):
``f = Lambda_La R(Psi/2) F`` on b and ``-f`` on a; ``w = Lambda_La T(Psi)^{-T} G`` with
``G = L0/2 T(Psi/2)^T ((R F) x rho) + M``: ``m_b = w``, ``m_a = f x d - w``.  They are spread onto
the element DOFs with the Hermite matrix H (forces) and the generalised rotation interpolation
Itilde (moments).  Tangent: ``B^T K_l B`` (K_l over the 12 spot variables, B = [H; Itilde] of
both spots) plus the dependence of Itilde on the triads at fixed moments.

``evaluate_links`` (the one callers use) does all of it analytically with the tuple kernels of
``beamfem._rotations``, tuple section (K_l: ``_link_blocks``, the same flat-variable chain rule as the HSR element's
``tangent``; Itilde and its triad derivative: ``_spot_full``), allocation-free per linker and
parallel over linkers (timings: docs/benchmarks.md, section 4).  It is tested against the complex-step
reference ``tests/oracles.py: evaluate_links_reference`` (spot loads ``link_gradient``, their
stiffness ``link_stiffness_complex_step``, explicit interpolation matrices).
"""
import numpy as np
from numba import njit, prange

from beamfem import _rotations as V
from beamfem._parallel import twins
from beamfem._rotations import _c3, coef_bundle, quat_conj, quat_from_rotvec, quat_mul
from beamfem.elements import _hsr_kernels as hk

POS = np.array([0, 1, 2, 6, 7, 8, 9, 10, 11, 15, 16, 17])  # [r1, t1, r2, t2] within the 21 DOFs
ROT = np.array([3, 4, 5, 12, 13, 14, 18, 19, 20])           # [th1, th2, th3]


@njit(cache=True)
def link_energy(pa, qa, pb, qb, Qa, Qb, shift, L0, cf, cm):
    """Elastic energy of one linker (pN um) and its material force F = (N, Q2, Q3)."""
    qLa = quat_mul(qa, Qa)
    qLb = quat_mul(qb, Qb)
    d = (pb[0] + shift[0] - pa[0], pb[1] + shift[1] - pa[1], pb[2] + shift[2] - pa[2])
    psi = V.rel_rotvec(qLa, qLb)
    gam = V.rot_t(V.scale(0.5, psi), V.scale(1.0 / L0, V.qrot_t(qLa, d)))
    F = np.array([cf[0] * (gam[0] - 1.0), cf[1] * gam[1], cf[2] * gam[2]])
    U = 0.5 * L0 * (F[0] * (gam[0] - 1.0) + F[1] * gam[1] + F[2] * gam[2])
    for i in range(3):
        U += 0.5 * cm[i] * psi[i] * psi[i] / L0
    return U, F


@njit(cache=True)
def spot_state(x, q1, q2, q3, l, xi):
    """Spot position (3,) and triad quaternion (4,) at parameter xi of an HSR element."""
    n = hk.hermite(xi)
    r = hk.centreline(x, l, n)
    L1, L2, _, _ = hk.lagrange3(xi)
    p1 = V.rel_rotvec(q3, q1)
    p2 = V.rel_rotvec(q3, q2)
    psi = np.array([L1 * p1[0] + L2 * p2[0], L1 * p1[1] + L2 * p2[1], L1 * p1[2] + L2 * p2[2]])
    return r, quat_mul(q3, quat_from_rotvec(psi))


@njit(cache=True)
def _spots_of_link(node_r, node_t, node_q, elem_nodes, elem_l, elems, xis):
    """Spot positions (2, 3), quaternions (2, 4) and parent element states of one linker."""
    ps = np.empty((2, 3))
    qs = np.empty((2, 4))
    st = []
    for s in range(2):
        e = elems[s]
        x, q1, q2, q3 = hk.gather(node_r, node_t, node_q, elem_nodes[e])
        p, q = spot_state(x, q1, q2, q3, elem_l[e], xis[s])
        ps[s] = p
        qs[s] = q
        st.append((x, q1, q2, q3, elem_l[e]))
    return ps, qs, st


# --- analytic linker tangent ---------------------------------------------------------------------

@njit(cache=True, forceinline=True)
def _neg(A):
    return V.m_scale(-1.0, A)


@njit(cache=True, forceinline=True)
def _rot_blk(L, A):
    """L A L^T (a local 3x3 block to spatial components)."""
    return V.m_mult(V.m_mul(L, A), L)


@njit(cache=True)
def _link_blocks(pa, qa, pb, qb, Qa, Qb, shift, L0, cf, cm):
    # "L0 < 0.0": False as a run-time bool, not the literal (a literal is a signature of its own, so
    # numba would compile the long _link_blocks_core once more)
    return _link_blocks_core(pa, qa, pb, qb, Qa, Qb, shift, L0, cf, cm, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), L0 < 0.0)


@njit(cache=True)
def _link_blocks_core(pa, qa, pb, qb, Qa, Qb, shift, L0, cf, cm, sF, sM, given):
    """Gradient (f_a, m_a, f_b, m_b) and the spatial 3x3 blocks of K_l, analytic.

    Flat variables of the linker: y = Lambda_La^T d and Psi; U(y, Psi) is the force-point energy
    of the HSR element at (rho = y / L0, psi = Psi / 2) times L0 plus Psi.C_M Psi / (2 L0), so
    H_yy = R C_F R^T / L0, H_Psi,y = Y / 2, H_Psi,Psi = L0/4 (d(T w)/dpsi + Y skew(rho) T) + C_M/L0
    (Y, w as in ``_hsr_kernels.tangent``).  Local increments u = Lambda_La^T (dp_b - dp_a),
    w_a, w_b = Lambda_La^T dtheta: dy = u + skew(y) w_a, dPsi = T(Psi)^{-1} (w_b - w_a); the
    geometric terms are those of the element's theta_3 (here theta_a) and T^{-T} G.
    Returns (f_a, m_a, f_b, m_b), (K_uu, K_ua, K_ub, K_au, K_aa, K_ab, K_bu, K_ba, K_bb) in spatial
    components, u standing for d = p_b - p_a (so K[p_a, .] = -K_u., K[p_b, .] = K_u.).
    """
    qLa = V.quat_mul_t(qa, Qa)
    qLb = V.quat_mul_t(qb, Qb)
    La = V.m_quat(qLa)
    d = (pb[0] + shift[0] - pa[0], pb[1] + shift[1] - pa[1], pb[2] + shift[2] - pa[2])
    psi = V.rel_rotvec(qLa, qLb)
    phi = V.scale(0.5, psi)
    y = V.m_tvec(La, d)
    rho = V.scale(1.0 / L0, y)
    sn, a1, a2, da1, da2, _, _ = coef_bundle(V.dot(phi, phi))
    Rm = V.m_odd_even(phi, sn, a1)
    Tm = V.m_odd_even(phi, a1, a2)
    gam = V.m_tvec(Rm, rho)
    F = (cf[0] * (gam[0] - 1.0), cf[1] * gam[1], cf[2] * gam[2])
    M = (cm[0] * psi[0] / L0, cm[1] * psi[1] / L0, cm[2] * psi[2] / L0)
    if given:  # stresses given (mixed tangent): the gradient returned is then theirs
        F = sF
        M = sM
    RF = V.m_vec(Rm, F)
    w = V.cross(F, gam)
    gy = RF
    gpsi = V.axpy(0.5 * L0, V.m_vec(Tm, w), M)
    cfv = (cf[0], cf[1], cf[2])
    Hrr = V.m_sandwich(Rm, cfv)
    Y = V.m_tmul(Tm, V.m_sub(V.m_skew(RF), hk._skew_mul(rho, Hrr)))
    Hf = V.m_add(V.m_odd_even_dir(phi, w, a1, a2, da1, da2), V.m_mul(hk._mul_skew(Y, rho), Tm))
    Hyy = V.m_scale(1.0 / L0, Hrr)
    HPP = V.m_axpy(0.25 * L0, Hf, (cm[0] / L0, 0.0, 0.0, 0.0, cm[1] / L0, 0.0, 0.0, 0.0, cm[2] / L0))
    xP = V.dot(psi, psi)
    _, b1, b2, db1, db2, _, _ = coef_bundle(xP)
    Ti = V.m_odd_even(psi, -0.5, _c3(xP))
    HPy = V.m_tmul(Ti, V.m_scale(0.5, Y))
    HyP = V.m_t(HPy)
    HPP = V.m_mul(V.m_tmul(Ti, HPP), Ti)
    gh = V.m_tvec(Ti, gpsi)  # local moment on b
    # chain through dy = u + skew(y) w_a, (T^-1 already in) dPsi = w_b - w_a
    Kuu = Hyy
    Kub = HyP
    Kbu = HPy
    Kbb = HPP
    Kua = V.m_sub(hk._mul_skew(Hyy, y), HyP)
    Kba = V.m_sub(hk._mul_skew(HPy, y), HPP)
    Kau = V.m_sub(_neg(hk._skew_mul(y, Hyy)), HPy)
    Kab = V.m_sub(_neg(hk._skew_mul(y, HyP)), HPP)
    Kaa = V.m_sub(_neg(hk._skew_mul(y, Kua)), Kba)
    # geometric: d(T^{-T} G)/dPsi = -T^{-T} d(T^T)[.] T^{-T} G, then times T^{-1}
    D = V.m_mul(V.m_tmul(Ti, V.m_odd_even_dir(psi, gh, -b1, b2, -db1, db2)), Ti)
    Kbb = V.m_sub(Kbb, D)
    Kba = V.m_add(Kba, D)
    Kab = V.m_add(Kab, D)
    Kaa = V.m_sub(Kaa, D)
    Sg = V.m_skew(gy)
    Kau = V.m_add(Kau, Sg)  # m_a contains (Lambda g_y) x d
    Kaa = V.m_add(Kaa, hk._mul_skew(Sg, y))
    ra = V.sub(V.cross(gy, y), gh)
    # dLambda_La[dtheta_a] of every spatial residual block: -skew(residual) dtheta_a
    Kua = V.m_sub(Kua, Sg)
    Kba = V.m_sub(Kba, V.m_skew(gh))
    Kaa = V.m_sub(Kaa, V.m_skew(ra))
    f = V.m_vec(La, gy)
    wv = V.m_vec(La, gh)
    ma = V.sub(V.cross(f, d), wv)
    grad = (V.scale(-1.0, f), ma, f, wv)
    blocks = (_rot_blk(La, Kuu), _rot_blk(La, Kua), _rot_blk(La, Kub), _rot_blk(La, Kau), _rot_blk(La, Kaa),
              _rot_blk(La, Kab), _rot_blk(La, Kbu), _rot_blk(La, Kba), _rot_blk(La, Kbb))
    return grad, blocks


@njit(cache=True)
def link_stiffness(pa, qa, pb, qb, Qa, Qb, shift, L0, cf, cm):
    """K_l (12, 12) = d gradient / d(p_a, theta_a, p_b, theta_b) (multiplicative, spatial theta),
    analytic (``_link_blocks``); equals the complex-step oracle ``tests/oracles.py:
    link_stiffness_complex_step`` to round-off."""
    _, B = _link_blocks(pa, qa, pb, qb, Qa, Qb, shift, L0, cf, cm)
    K = np.empty((12, 12))
    _link_blocks_to(K, B)
    return K


@njit(cache=True, forceinline=True)
def _link_block(B, r, c):
    """Block (r, c) of K_l over (p_a, theta_a, p_b, theta_b) from the 9 (u, a, b) blocks."""
    ir = (0, 1, 0, 2)[r]
    ic = (0, 1, 0, 2)[c]
    sg = (-1.0 if r == 0 else 1.0) * (-1.0 if c == 0 else 1.0)  # d = p_b - p_a
    return V.m_scale(sg, B[3 * ir + ic])


@njit(cache=True)
def _link_blocks_to(K, B):
    for r in range(4):
        for c in range(4):
            hk._blk_set(K, r, c, _link_block(B, r, c))


@njit(cache=True)
def _spot_full(node_r, node_t, node_q, nodes, l, xi, m, want_kg):
    """One spot of a linker inside an HSR element (all spatial components):

    p (position), q_s (triad quaternion, Lambda_3 exp(Psi(xi))), n (Hermite weights of r1, t1,
    r2, t2, with the l/2 on tangents), It = (I_1, I_2, I_3): dtheta_spot = sum_i I_i dtheta_i
    (generalised rotation interpolation), and if want_kg the 3x3 blocks Kg[i][j] of
    d(Itilde^T m)/d(theta_1, theta_2, theta_3) at fixed spot moment m (the triad dependence of
    the interpolation): with mu = Lambda_3^T m, v = T(psi)^T mu, a_i = T_i^{-T} v,
    P = d(T^T mu)/dpsi:  Kg_ij = L_i L_j T_i^{-T} P T_j^{-1} - delta_ij L_i T_i^{-T} d(T^T a_i)/dPsi_i
    T_i^{-1} (i, j = 1, 2), Kg_i3 = -sum_j Kg_ij + L_i (T_i^{-T} T^T skew(mu) - skew(a_i)),
    Kg_3j = -(Kg_1j + Kg_2j) (local, then rotated by Lambda_3).  m is only read if want_kg.
    """
    xi2 = xi * xi
    n0 = (2.0 - 3.0 * xi + xi2 * xi) / 4.0
    n1 = 0.5 * l * (1.0 - xi - xi2 + xi2 * xi) / 4.0
    n2 = (2.0 + 3.0 * xi - xi2 * xi) / 4.0
    n3 = 0.5 * l * (-1.0 - xi + xi2 + xi2 * xi) / 4.0
    r1 = node_r[nodes[0]]
    t1 = node_t[nodes[0]]
    r2 = node_r[nodes[1]]
    t2 = node_t[nodes[1]]
    p = (n0 * r1[0] + n1 * t1[0] + n2 * r2[0] + n3 * t2[0],
         n0 * r1[1] + n1 * t1[1] + n2 * r2[1] + n3 * t2[1],
         n0 * r1[2] + n1 * t1[2] + n2 * r2[2] + n3 * t2[2])
    q1 = node_q[nodes[0]]
    q2 = node_q[nodes[1]]
    q3 = node_q[nodes[2]]
    psi1 = V.rel_rotvec(q3, q1)
    psi2 = V.rel_rotvec(q3, q2)
    L1 = 0.5 * xi * (xi - 1.0)
    L2 = 0.5 * xi * (xi + 1.0)
    psi = V.axpy(L1, psi1, V.scale(L2, psi2))
    qs = V.quat_mul_t(q3, V.quat_exp(psi))
    L3 = V.m_quat(q3)
    x1 = V.dot(psi1, psi1)
    x2 = V.dot(psi2, psi2)
    Ti1 = V.m_odd_even(psi1, -0.5, _c3(x1))
    Ti2 = V.m_odd_even(psi2, -0.5, _c3(x2))
    _, c1, c2, dc1, dc2, _, _ = coef_bundle(V.dot(psi, psi))
    Tm = V.m_odd_even(psi, c1, c2)
    I1 = _rot_blk(L3, V.m_scale(L1, V.m_mul(Tm, Ti1)))
    I2 = _rot_blk(L3, V.m_scale(L2, V.m_mul(Tm, Ti2)))
    I3 = V.m_sub(V.m_eye(1.0), V.m_add(I1, I2))
    Z = V.m_eye(0.0)
    kg = (Z, Z, Z, Z, Z, Z, Z, Z, Z)
    if want_kg:
        mu = V.m_tvec(L3, m)
        v = V.m_tvec(Tm, mu)
        a1 = V.m_tvec(Ti1, v)
        a2 = V.m_tvec(Ti2, v)
        P = V.m_odd_even_dir(psi, mu, -c1, c2, -dc1, dc2)
        _, e1, e2, de1, de2, _, _ = coef_bundle(x1)
        D1 = V.m_mul(V.m_tmul(Ti1, V.m_odd_even_dir(psi1, a1, -e1, e2, -de1, de2)), Ti1)
        _, e1, e2, de1, de2, _, _ = coef_bundle(x2)
        D2 = V.m_mul(V.m_tmul(Ti2, V.m_odd_even_dir(psi2, a2, -e1, e2, -de1, de2)), Ti2)
        P1 = V.m_tmul(Ti1, P)
        P2 = V.m_tmul(Ti2, P)
        k11 = V.m_sub(V.m_scale(L1 * L1, V.m_mul(P1, Ti1)), V.m_scale(L1, D1))
        k12 = V.m_scale(L1 * L2, V.m_mul(P1, Ti2))
        k21 = V.m_scale(L2 * L1, V.m_mul(P2, Ti1))
        k22 = V.m_sub(V.m_scale(L2 * L2, V.m_mul(P2, Ti2)), V.m_scale(L2, D2))
        E = hk._mul_skew(V.m_t(Tm), mu)  # T^T skew(mu)
        k13 = V.m_axpy(L1, V.m_sub(V.m_tmul(Ti1, E), V.m_skew(a1)), _neg(V.m_add(k11, k12)))
        k23 = V.m_axpy(L2, V.m_sub(V.m_tmul(Ti2, E), V.m_skew(a2)), _neg(V.m_add(k21, k22)))
        k31 = _neg(V.m_add(k11, k21))
        k32 = _neg(V.m_add(k12, k22))
        k33 = _neg(V.m_add(k13, k23))
        kg = (_rot_blk(L3, k11), _rot_blk(L3, k12), _rot_blk(L3, k13), _rot_blk(L3, k21), _rot_blk(L3, k22),
              _rot_blk(L3, k23), _rot_blk(L3, k31), _rot_blk(L3, k32), _rot_blk(L3, k33))
    return p, qs, (n0, n1, n2, n3), (I1, I2, I3), kg


_POSB = (0, 2, 3, 5)  # element 3-blocks of r1, t1, r2, t2
_ROTB = (1, 4, 6)     # element 3-blocks of theta_1, theta_2, theta_3


@njit(cache=True, forceinline=True)
def _spot_residual(res, k, o, n, It, f, m):
    """res[k, o:o+21] = B^T (f, m) of one spot: n_a f on r1, t1, r2, t2, I_j^T m on theta_j."""
    for a in range(4):
        for i in range(3):
            res[k, o + 3 * _POSB[a] + i] = n[a] * f[i]
    I1, I2, I3 = It
    m1 = V.m_tvec(I1, m)
    m2 = V.m_tvec(I2, m)
    m3 = V.m_tvec(I3, m)
    for i in range(3):
        res[k, o + 3 + i] = m1[i]
        res[k, o + 12 + i] = m2[i]
        res[k, o + 18 + i] = m3[i]


@njit(cache=True)
def _evaluate_link(k, res, kt, node_r, node_t, node_q, elem_nodes, elem_l, link_elem, link_xi, link_Q,
                   link_shift, link_L0, cf, cm, want_tangent, sF, sM, given):
    """Residual res[k] (42,) and, if asked, tangent kt[k] (42, 42) of linker k (see evaluate_links);
    with ``given`` the tangent uses the stresses sF[k], sM[k] (``evaluate_links_mixed``)."""
    ea = link_elem[k, 0]
    eb = link_elem[k, 1]
    z3 = (0.0, 0.0, 0.0)
    # want_kg as run-time bools, not literals: one compiled signature of the long _spot_full
    # (docs/benchmarks.md, section 12)
    no_kg = link_L0[k] < 0.0
    pa, qa, na, Ia, _ = _spot_full(node_r, node_t, node_q, elem_nodes[ea], elem_l[ea], link_xi[k, 0], z3, no_kg)
    pb, qb, nb, Ib, _ = _spot_full(node_r, node_t, node_q, elem_nodes[eb], elem_l[eb], link_xi[k, 1], z3, no_kg)
    grad, B = _link_blocks(pa, qa, pb, qb, link_Q[k, 0], link_Q[k, 1], link_shift[k], link_L0[k], cf, cm)
    # DOF offsets as run-time int64, not literals: one compiled signature of each helper
    _spot_residual(res, k, np.int64(0), na, Ia, grad[0], grad[1])
    _spot_residual(res, k, np.int64(21), nb, Ib, grad[2], grad[3])
    if not want_tangent:
        return
    if given:  # sF, sM are one-row stand-ins otherwise
        grad, B = _link_blocks_core(pa, qa, pb, qb, link_Q[k, 0], link_Q[k, 1], link_shift[k], link_L0[k], cf, cm,
                                    (sF[k, 0], sF[k, 1], sF[k, 2]), (sM[k, 0], sM[k, 1], sM[k, 2]), given)
    _link_tangent(kt[k], B, grad, na, nb, Ia, Ib, node_r, node_t, node_q, elem_nodes, elem_l, ea, eb, link_xi[k],
                  not no_kg)


@njit(cache=True)
def _link_tangent(K, B, grad, na, nb, Ia, Ib, node_r, node_t, node_q, elem_nodes, elem_l, ea, eb, xi, kg_on):
    """K (42, 42) = B^T K_l B + d(Itilde^T m)/dtheta of one linker from its 9 blocks B and spot
    moments grad[1], grad[3] (kg_on: True, passed as a run-time bool; see ``_evaluate_link``)."""
    # B^T K_l B pair by pair of spots; the blocks are passed one by one (literal tuple indices:
    # numba copies a tuple of 3x3 tuples that is indexed at run time: docs/benchmarks.md, section 4)
    Kuu, Kua, Kub, Kau, Kaa, Kab, Kbu, Kba, Kbb = B
    # block offsets of spots a and b as run-time int64: literal ints would give each call a
    # compiled signature of its own (docs/benchmarks.md, section 12)
    a0, b0 = np.int64(0), np.int64(7)
    _pair(K, a0, a0, na, na, Ia, Ia, 1.0, Kuu, -1.0, Kua, -1.0, Kau, Kaa)  # d = p_b - p_a
    _pair(K, a0, b0, na, nb, Ia, Ib, -1.0, Kuu, -1.0, Kub, 1.0, Kau, Kab)
    _pair(K, b0, a0, nb, na, Ib, Ia, -1.0, Kuu, 1.0, Kua, -1.0, Kbu, Kba)
    _pair(K, b0, b0, nb, nb, Ib, Ib, 1.0, Kuu, 1.0, Kub, 1.0, Kbu, Kbb)
    # triad dependence of the rotation interpolation at fixed spot moments
    _, _, _, _, kg = _spot_full(node_r, node_t, node_q, elem_nodes[ea], elem_l[ea], xi[0], grad[1], kg_on)
    _add_kg(K, a0, kg)
    _, _, _, _, kg = _spot_full(node_r, node_t, node_q, elem_nodes[eb], elem_l[eb], xi[1], grad[3], kg_on)
    _add_kg(K, b0, kg)


@njit(cache=True, forceinline=True)
def _pos_blocks(K, bi, bj, n, A, row):
    """Blocks n_a A at (position block a of row/column group bi, block bj) for a = 0..3."""
    for a in range(4):
        if row:
            hk._blk_set(K, bi + _POSB[a], bj, V.m_scale(n[a], A))
        else:
            hk._blk_set(K, bj, bi + _POSB[a], V.m_scale(n[a], A))


@njit(cache=True)
def _pair(K, bs, bt, ns, nt, Is, It, spp, Kpp, spr, Kpr, srp, Krp, Krr):
    """Spot pair (s, t) of B^T K_l B into the element blocks starting at bs (rows), bt (columns):
    [pos, pos] = n_a n_b Kpp, [pos, rot_j] = n_a Kpr I_j, [rot_i, pos] = I_i^T Krp n_b,
    [rot_i, rot_j] = I_i^T Krr I_j; spp, spr, srp: signs of Kpp, Kpr, Krp."""
    for a in range(4):
        for b in range(4):
            hk._blk_set(K, bs + _POSB[a], bt + _POSB[b], V.m_scale(spp * ns[a] * nt[b], Kpp))
    I1, I2, I3 = It
    J1, J2, J3 = Is
    row, col = np.bool_(True), np.bool_(False)  # run-time bools: one signature of _pos_blocks
    _pos_blocks(K, bs, bt + 1, ns, V.m_scale(spr, V.m_mul(Kpr, I1)), row)
    _pos_blocks(K, bs, bt + 4, ns, V.m_scale(spr, V.m_mul(Kpr, I2)), row)
    _pos_blocks(K, bs, bt + 6, ns, V.m_scale(spr, V.m_mul(Kpr, I3)), row)
    _pos_blocks(K, bt, bs + 1, nt, V.m_scale(srp, V.m_tmul(J1, Krp)), col)
    _pos_blocks(K, bt, bs + 4, nt, V.m_scale(srp, V.m_tmul(J2, Krp)), col)
    _pos_blocks(K, bt, bs + 6, nt, V.m_scale(srp, V.m_tmul(J3, Krp)), col)
    A1 = V.m_mul(Krr, I1)
    A2 = V.m_mul(Krr, I2)
    A3 = V.m_mul(Krr, I3)
    hk._blk_set(K, bs + 1, bt + 1, V.m_tmul(J1, A1))
    hk._blk_set(K, bs + 1, bt + 4, V.m_tmul(J1, A2))
    hk._blk_set(K, bs + 1, bt + 6, V.m_tmul(J1, A3))
    hk._blk_set(K, bs + 4, bt + 1, V.m_tmul(J2, A1))
    hk._blk_set(K, bs + 4, bt + 4, V.m_tmul(J2, A2))
    hk._blk_set(K, bs + 4, bt + 6, V.m_tmul(J2, A3))
    hk._blk_set(K, bs + 6, bt + 1, V.m_tmul(J3, A1))
    hk._blk_set(K, bs + 6, bt + 4, V.m_tmul(J3, A2))
    hk._blk_set(K, bs + 6, bt + 6, V.m_tmul(J3, A3))


@njit(cache=True, forceinline=True)
def _add_kg(K, b0, kg):
    """Add the 3x3 blocks kg (rows/columns theta_1, theta_2, theta_3) at element block offset b0."""
    hk._blk_add(K, b0 + 1, b0 + 1, 1.0, kg[0])
    hk._blk_add(K, b0 + 1, b0 + 4, 1.0, kg[1])
    hk._blk_add(K, b0 + 1, b0 + 6, 1.0, kg[2])
    hk._blk_add(K, b0 + 4, b0 + 1, 1.0, kg[3])
    hk._blk_add(K, b0 + 4, b0 + 4, 1.0, kg[4])
    hk._blk_add(K, b0 + 4, b0 + 6, 1.0, kg[5])
    hk._blk_add(K, b0 + 6, b0 + 1, 1.0, kg[6])
    hk._blk_add(K, b0 + 6, b0 + 4, 1.0, kg[7])
    hk._blk_add(K, b0 + 6, b0 + 6, 1.0, kg[8])


# the linker loops' size from which they run on the threads (docs/benchmarks.md, section 22)
PARALLEL_MIN_LINKS = 256


def evaluate_links_mixed(node_r, node_t, node_q, elem_nodes, elem_l, link_elem, link_xi, link_Q, link_shift,
                         link_L0, cf, cm, sF, sM):
    """Residuals (nl, 42) and tangents (nl, 42, 42) of all linkers, the tangents with the linkers'
    stress resultants given (sF, sM (nl, 3)): the condensed tangent of the mixed-integration-point
    Newton (``beamfem.mixed``); the residuals are the ordinary ones."""
    sF = np.ascontiguousarray(sF, dtype=np.float64)
    sM = np.ascontiguousarray(sM, dtype=np.float64)
    return _evaluate_links(node_r, node_t, node_q, elem_nodes, elem_l, link_elem, link_xi, link_Q, link_shift,
                           link_L0, cf, cm, True, sF, sM, True)


def link_strains_all(node_r, node_t, node_q, elem_nodes, elem_l, link_elem, link_xi, link_Q, link_shift, link_L0):
    """R(Psi/2)^T rho (nl, 3) (= Gamma + E1) and K = Psi / L0 (nl, 3) of every linker (called twice
    per mixed Newton update; on both threads from PARALLEL_MIN_LINKS on, the same numbers)."""
    nl = link_elem.shape[0]
    G = np.empty((nl, 3))
    Kp = np.empty((nl, 3))
    kern = _link_strains_loop.pick(nl)
    kern(node_r, node_t, node_q, elem_nodes, elem_l, link_elem, link_xi, link_Q, link_shift, link_L0, G, Kp)
    return G, Kp


@njit(cache=True)
def _link_strain_one(k, node_r, node_t, node_q, elem_nodes, elem_l, link_elem, link_xi, link_Q, link_shift,
                     link_L0, G, Kp):
    z3 = (0.0, 0.0, 0.0)
    ea = link_elem[k, 0]
    eb = link_elem[k, 1]
    no_kg = link_L0[k] < 0.0  # False, not the literal: _evaluate_link's signature of _spot_full
    pa, qa, _, _, _ = _spot_full(node_r, node_t, node_q, elem_nodes[ea], elem_l[ea], link_xi[k, 0], z3, no_kg)
    pb, qb, _, _, _ = _spot_full(node_r, node_t, node_q, elem_nodes[eb], elem_l[eb], link_xi[k, 1], z3, no_kg)
    qLa = V.quat_mul_t(qa, link_Q[k, 0])
    qLb = V.quat_mul_t(qb, link_Q[k, 1])
    sh = link_shift[k]
    d = (pb[0] + sh[0] - pa[0], pb[1] + sh[1] - pa[1], pb[2] + sh[2] - pa[2])
    psi = V.rel_rotvec(qLa, qLb)
    rho = V.scale(1.0 / link_L0[k], V.m_tvec(V.m_quat(qLa), d))
    gam = V.rot_t(V.scale(0.5, psi), rho)
    for i in range(3):
        G[k, i] = gam[i]
        Kp[k, i] = psi[i] / link_L0[k]


@twins(PARALLEL_MIN_LINKS)
def _link_strains_loop(node_r, node_t, node_q, elem_nodes, elem_l, link_elem, link_xi, link_Q, link_shift,
                       link_L0, G, Kp):
    for k in prange(link_elem.shape[0]):
        # int64 index: one signature of _link_strain_one for both forms (a parallel prange gives uint64)
        _link_strain_one(np.int64(k), node_r, node_t, node_q, elem_nodes, elem_l, link_elem, link_xi, link_Q,
                         link_shift, link_L0, G, Kp)


def evaluate_links(node_r, node_t, node_q, elem_nodes, elem_l, link_elem, link_xi, link_Q, link_shift,
                   link_L0, cf, cm, want_tangent):
    """Residual vectors (nl, 42) and tangents (nl, 42, 42) of all linkers on [element A, element B]
    DOFs: res = B^T g (B = [H; Itilde] of both spots, g the spot loads), K = B^T K_l B +
    d(Itilde^T m)/dtheta, everything analytic (``_link_blocks``, ``_spot_full``); equals
    ``tests/oracles.py: evaluate_links_reference`` (complex step) to round-off."""
    # typed stand-ins for the stresses (never read): the ordinary and the mixed path share one
    # compiled _evaluate_link (one cold compilation per signature: docs/benchmarks.md, section 12)
    none = np.zeros((1, 3))
    return _evaluate_links(node_r, node_t, node_q, elem_nodes, elem_l, link_elem, link_xi, link_Q, link_shift,
                           link_L0, cf, cm, bool(want_tangent), none, none, False)


def _evaluate_links(node_r, node_t, node_q, elem_nodes, elem_l, link_elem, link_xi, link_Q, link_shift,
                    link_L0, cf, cm, want_tangent, sF, sM, given):
    kern = _evaluate_links_loop.pick(link_elem.shape[0])
    return kern(node_r, node_t, node_q, elem_nodes, elem_l, link_elem, link_xi, link_Q, link_shift,
                link_L0, cf, cm, want_tangent, sF, sM, given)


@twins(PARALLEL_MIN_LINKS)
def _evaluate_links_loop(node_r, node_t, node_q, elem_nodes, elem_l, link_elem, link_xi, link_Q, link_shift,
                         link_L0, cf, cm, want_tangent, sF, sM, given):
    nl = link_elem.shape[0]
    res = np.empty((nl, 42))
    kt = np.empty((nl if want_tangent else 0, 42, 42))  # every entry is set by _evaluate_link
    for k in prange(nl):
        # int64 index: one signature of _evaluate_link for both forms (a parallel prange gives uint64)
        _evaluate_link(np.int64(k), res, kt, node_r, node_t, node_q, elem_nodes, elem_l, link_elem, link_xi,
                       link_Q, link_shift, link_L0, cf, cm, want_tangent, sF, sM, given)
    return res, kt


def evaluate_links_at_nodes(node_r, node_q, link_nodes, link_Q, link_shift, link_L0, cf, cm, want_tangent,
                            sF=None, sM=None):
    """Residual vectors (nl, 12) and tangents (nl, 12, 12) over (r_a, theta_a, r_b, theta_b) of
    linkers whose two spots are nodes ``link_nodes`` (nl, 2): a spot at a node is the node's
    position and triad, so B is the identity and the Itilde term vanishes, and the linker's own
    gradient and K_l (``_link_blocks``) are the whole of it.  They equal the 12 node columns of
    ``evaluate_links`` at |xi| = 1, whose other 30 hold round-off, without computing those.  With
    ``sF``, ``sM`` (nl, 3) the tangents use those stresses (``beamfem.mixed``); the residuals are
    the ordinary ones."""
    given = sF is not None
    none = np.zeros((1, 3))
    sF = none if sF is None else np.ascontiguousarray(sF, dtype=np.float64)
    sM = none if sM is None else np.ascontiguousarray(sM, dtype=np.float64)
    kern = _links_at_nodes_loop.pick(link_nodes.shape[0])
    return kern(node_r, node_q, link_nodes, link_Q, link_shift, link_L0, cf, cm, bool(want_tangent or given),
                sF, sM, given)


@njit(cache=True)
def _evaluate_link_at_nodes(k, res, kt, node_r, node_q, link_nodes, link_Q, link_shift, link_L0, cf, cm,
                            want_tangent, sF, sM, given):
    """Residual res[k] (12,) and, if asked, tangent kt[k] (12, 12) of linker k between two nodes
    (``evaluate_links_at_nodes``); the same tuple types as ``_evaluate_link``'s, so one compiled
    ``_link_blocks_core`` serves both."""
    ra = node_r[link_nodes[k, 0]]
    rb = node_r[link_nodes[k, 1]]
    qa = node_q[link_nodes[k, 0]]
    qb = node_q[link_nodes[k, 1]]
    pa = (ra[0], ra[1], ra[2])
    pb = (rb[0], rb[1], rb[2])
    qa = (qa[0], qa[1], qa[2], qa[3])
    qb = (qb[0], qb[1], qb[2], qb[3])
    grad, B = _link_blocks(pa, qa, pb, qb, link_Q[k, 0], link_Q[k, 1], link_shift[k], link_L0[k], cf, cm)
    for j in range(4):
        g = grad[j]
        for i in range(3):
            res[k, 3 * j + i] = g[i]
    if not want_tangent:
        return
    if given:  # sF, sM are one-row stand-ins otherwise
        grad, B = _link_blocks_core(pa, qa, pb, qb, link_Q[k, 0], link_Q[k, 1], link_shift[k], link_L0[k], cf, cm,
                                    (sF[k, 0], sF[k, 1], sF[k, 2]), (sM[k, 0], sM[k, 1], sM[k, 2]), given)
    _link_blocks_to(kt[k], B)


@twins(PARALLEL_MIN_LINKS)
def _links_at_nodes_loop(node_r, node_q, link_nodes, link_Q, link_shift, link_L0, cf, cm, want_tangent, sF, sM,
                         given):
    nl = link_nodes.shape[0]
    res = np.empty((nl, 12))
    kt = np.empty((nl if want_tangent else 0, 12, 12))  # every entry is set by _link_blocks_to
    for k in prange(nl):
        # int64 index: one signature of _evaluate_link_at_nodes for both forms (prange gives uint64)
        _evaluate_link_at_nodes(np.int64(k), res, kt, node_r, node_q, link_nodes, link_Q, link_shift, link_L0,
                                cf, cm, want_tangent, sF, sM, given)
    return res, kt


@njit(cache=True)
def link_forces(node_r, node_t, node_q, elem_nodes, elem_l, link_elem, link_xi, link_Q, link_shift, link_L0, cf, cm):
    """Energy (nl,) and material force (nl, 3) = (N, Q2, Q3) of every linker."""
    nl = link_elem.shape[0]
    U = np.zeros(nl)
    F = np.zeros((nl, 3))
    for k in range(nl):
        ps, qs, _ = _spots_of_link(node_r, node_t, node_q, elem_nodes, elem_l, link_elem[k], link_xi[k])
        U[k], F[k] = link_energy(ps[0], qs[0], ps[1], qs[1], link_Q[k, 0], link_Q[k, 1], link_shift[k], link_L0[k], cf, cm)
    return U, F


@njit(cache=True)
def joint_rotation(q_spot, q_link):
    """Frozen material relative rotation Q = Lambda_spot^T Lambda_link (quaternion)."""
    return quat_mul(quat_conj(q_spot), q_link)


@njit(cache=True)
def _spot_state_into(k, pos, g1, node_r, node_t, node_q, elem_nodes, elem_l, elem, xi):
    x, q1, q2, q3 = hk.gather(node_r, node_t, node_q, elem_nodes[elem[k]])
    p, q = spot_state(x, q1, q2, q3, elem_l[elem[k]], xi[k])
    pos[k] = p
    g1[k, 0] = 1.0 - 2.0 * (q[2] * q[2] + q[3] * q[3])
    g1[k, 1] = 2.0 * (q[1] * q[2] + q[0] * q[3])
    g1[k, 2] = 2.0 * (q[1] * q[3] - q[0] * q[2])


# the binding pass evaluates all 34 194 spots of the paper scene each step; the size from which
# the spot loop runs on the threads: docs/benchmarks.md, section 22
PARALLEL_MIN_SPOTS = 4096


@twins(PARALLEL_MIN_SPOTS)
def _spot_states_loop(node_r, node_t, node_q, elem_nodes, elem_l, elem, xi, pos, g1):
    for k in prange(elem.shape[0]):
        # int64 index: one signature of _spot_state_into for both forms (a parallel prange gives uint64)
        _spot_state_into(np.int64(k), pos, g1, node_r, node_t, node_q, elem_nodes, elem_l, elem, xi)


def spot_states_all(node_r, node_t, node_q, elem_nodes, elem_l, elem, xi):
    """Positions (n, 3) and first base vectors g1 (n, 3) at points (elem[k], xi[k]) of HSR elements
    (each point alone: the threaded loop, from ``PARALLEL_MIN_SPOTS`` on, equals the serial one)."""
    n = elem.shape[0]
    pos = np.empty((n, 3))
    g1 = np.empty((n, 3))
    _spot_states_loop.pick(n)(node_r, node_t, node_q, elem_nodes, elem_l, elem, xi, pos, g1)
    return pos, g1

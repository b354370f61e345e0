"""Reference implementations the tests (and a few benchmarks) compare the library against.

Each oracle computes what a library routine computes by a different, simpler or slower method,
and is used only to check it: none runs in the pipeline.

* ``tangent_complex_step``: the HSR element's consistent tangent by complex-step differentiation
  of its residual (column k ``Im R(x + i h e_k) / h``, a rotation DOF perturbed multiplicatively,
  ``q <- quat(exp(i h e_k)) q``; exact to round-off, no step-size error), the reference of the
  analytic ``_hsr_kernels.tangent``;
* ``residual_arrays``: the HSR residual written with small numpy arrays and explicit matrices, an
  independent implementation of the tuple kernel ``_hsr_kernels.residual``; ``energy_parts``:
  its element energy (axial, shear, torsion, bending) the same way, the reference of
  ``HSRElements.energies``; ``reference_strains``: the strains of one element the same way, the
  reference of the tuple kernel ``_hsr_kernels.strains_all`` (which also sets the stress-free
  strains);
* ``link_gradient``, ``link_stiffness_complex_step``, ``evaluate_links_reference``: the linker's
  spot loads, their complex-step stiffness and the element vectors and tangents assembled from
  them with explicit interpolation matrices, the reference of ``_link_kernels.evaluate_links``;
* ``_spin_tangent_complex_step``: the spin drag's tangent by complex steps, the reference of the
  closed form in ``_drag_kernels``;
* ``TreeSearch``: the binding search's candidate pairs by scipy's periodic k-d tree, the same
  interface as ``pipelines.network.linkers._CellGrid`` (the periodic cell list it checks).
"""
import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from beamfem import _rotations as V
from beamfem._drag_kernels import _spin_moment
from beamfem._rotations import (cross3, dot3, mtv3, mv3, quat_from_rotvec, quat_mul, relative_rotvec,
                                rotmat_from_quat, rotmat_from_rotvec, tmat, tmat_dir, tmat_inv)
from beamfem.elements import _hsr_kernels as hk
from beamfem.elements._hsr_kernels import (CS_STEP, NDOF, R1, R2, T1, T2, TH1, TH2, TH3, WF, WM, XF, XM,
                                           _perturbed, _residual, centreline, hermite_d, lagrange3)
from beamfem.elements._link_kernels import POS, ROT, _spots_of_link

CS = 1e-30  # complex step of the linker oracles (no subtraction: any tiny step is exact)


# --- HSR element --------------------------------------------------------------------------------

@njit(cache=True)
def reference_strains(x, q1, q2, q3, l, jf, jm):
    """Gamma = Lambda^T r' at the force points and K = T^T Psi' at the moment points of one element,
    in small numpy arrays and explicit matrices: the reference of ``_hsr_kernels.strains_all``."""
    g0 = np.zeros((3, 3))
    k0 = np.zeros((3, 3))
    lam3 = rotmat_from_quat(q3)
    psi1 = relative_rotvec(q3, q1)
    psi2 = relative_rotvec(q3, q2)
    for g in range(3):
        rp = centreline(x, l, hermite_d(XF[g]) / jf[g])
        L1, L2, _, _ = lagrange3(XF[g])
        g0[g] = mtv3(rotmat_from_rotvec(L1 * psi1 + L2 * psi2), mtv3(lam3, rp))
    for g in range(3):
        L1, L2, dL1, dL2 = lagrange3(XM[g])
        k0[g] = mtv3(tmat(L1 * psi1 + L2 * psi2), (dL1 * psi1 + dL2 * psi2) / jm[g])
    return g0, k0


@njit(cache=True)
def energy_parts(x, q1, q2, q3, l, jf, jm, g0, k0, cf, cm):
    """Elastic energy split (axial, shear, torsion, bending), pN um, with the residual's quadrature,
    in small numpy arrays and explicit matrices: the reference of ``HSRElements.energies``."""
    out = np.zeros(4)
    lam3 = rotmat_from_quat(q3)
    psi1 = relative_rotvec(q3, q1)
    psi2 = relative_rotvec(q3, q2)
    for g in range(3):
        J = jf[g]
        rp = centreline(x, l, hermite_d(XF[g]) / J)
        L1, L2, _, _ = lagrange3(XF[g])
        gam = mtv3(rotmat_from_rotvec(L1 * psi1 + L2 * psi2), mtv3(lam3, rp)) - g0[g]
        out[0] += 0.5 * WF[g] * J * cf[0] * gam[0] ** 2
        out[1] += 0.5 * WF[g] * J * (cf[1] * gam[1] ** 2 + cf[2] * gam[2] ** 2)
    for g in range(3):
        J = jm[g]
        L1, L2, dL1, dL2 = lagrange3(XM[g])
        psi = L1 * psi1 + L2 * psi2
        kap = mtv3(tmat(psi), (dL1 * psi1 + dL2 * psi2) / J) - k0[g]
        out[2] += 0.5 * WM[g] * J * cm[0] * kap[0] ** 2
        out[3] += 0.5 * WM[g] * J * (cm[1] * kap[1] ** 2 + cm[2] * kap[2] ** 2)
    return out


@njit(cache=True)
def residual_arrays(x, q1, q2, q3, l, jf, jm, g0, k0, cf, cm):
    """The residual written with small numpy arrays and explicit matrices (9x slower than
    ``residual``): an independent implementation kept as a cross-check of the tuple kernel.

    x: [r1, t1, r2, t2] (12,); q1, q2, q3: nodal quaternions (left, right, middle);
    l: reference length; jf, jm: reference Jacobians at force/moment points; g0, k0: reference
    strains (3, 3); cf = (EA, GA2, GA3), cm = (GIp, EI2, EI3).  Units: forces pN, moments pN um.
    """
    zc = 0.0 * x[0] * q1[0] * q2[0] * q3[0]  # zero of the promoted (real or complex) type
    res = np.zeros(NDOF) + zc
    lam3 = rotmat_from_quat(q3)
    psi1 = relative_rotvec(q3, q1)
    psi2 = relative_rotvec(q3, q2)
    G1 = np.zeros(3) + zc
    G2 = np.zeros(3) + zc
    h = 0.5 * l
    for g in range(3):  # force (Gamma) terms, Lobatto points
        J = jf[g]
        W = WF[g] * J
        dn = hermite_d(XF[g]) / J
        rp = centreline(x, l, dn)
        L1, L2, _, _ = lagrange3(XF[g])
        psi = L1 * psi1 + L2 * psi2
        rm = rotmat_from_rotvec(psi)
        rho = mtv3(lam3, rp)
        gam = mtv3(rm, rho)
        F = np.zeros(3) + zc
        for i in range(3):
            F[i] = cf[i] * (gam[i] - g0[g, i])
        RF = mv3(rm, F)
        f = mv3(lam3, RF)
        for i in range(3):
            res[R1 + i] += W * dn[0] * f[i]
            res[T1 + i] += W * h * dn[1] * f[i]
            res[R2 + i] += W * dn[2] * f[i]
            res[T2 + i] += W * h * dn[3] * f[i]
        fr = cross3(f, rp)
        gpsi = mtv3(tmat(psi), cross3(RF, rho))
        for i in range(3):
            res[TH3 + i] += W * fr[i]
            G1[i] += W * L1 * gpsi[i]
            G2[i] += W * L2 * gpsi[i]
    e = np.zeros(3)
    for g in range(3):  # moment (K) terms, Gauss points
        J = jm[g]
        W = WM[g] * J
        L1, L2, dL1, dL2 = lagrange3(XM[g])
        psi = L1 * psi1 + L2 * psi2
        psip = (dL1 * psi1 + dL2 * psi2) / J
        T = tmat(psi)
        kap = mtv3(T, psip)
        M = np.zeros(3) + zc
        for i in range(3):
            M[i] = cm[i] * (kap[i] - k0[g, i])
        TM = mv3(T, M)
        gpsi = np.zeros(3) + zc
        for j in range(3):
            e[:] = 0.0
            e[j] = 1.0
            gpsi[j] = dot3(psip, mv3(tmat_dir(psi, e), M))
        for i in range(3):
            G1[i] += W * (dL1 / J * TM[i] + L1 * gpsi[i])
            G2[i] += W * (dL2 / J * TM[i] + L2 * gpsi[i])
    r1 = mv3(lam3, mtv3(tmat_inv(psi1), G1))
    r2 = mv3(lam3, mtv3(tmat_inv(psi2), G2))
    for i in range(3):
        res[TH1 + i] += r1[i]
        res[TH2 + i] += r2[i]
        res[TH3 + i] -= r1[i] + r2[i]
    return res


@njit(cache=True)
def _left_perturb(qc, q, k, hstep):
    """qc <- (1, i h e_k / 2) q: the multiplicative perturbation exp(i h e_k) q to first order in h
    (exact for complex step: h^2 terms are below round-off)."""
    a = 0.5j * hstep
    v = (a if k == 0 else 0.0, a if k == 1 else 0.0, a if k == 2 else 0.0)
    qc[0] = q[0] - v[0] * q[1] - v[1] * q[2] - v[2] * q[3]
    qc[1] = q[1] + v[0] * q[0] + v[1] * q[3] - v[2] * q[2]
    qc[2] = q[2] - v[0] * q[3] + v[1] * q[0] + v[2] * q[1]
    qc[3] = q[3] + v[0] * q[2] - v[1] * q[1] + v[2] * q[0]


@njit(cache=True)
def tangent_complex_step(x, q1, q2, q3, l, jf, jm, g0, k0, cf, cm):
    """Consistent element tangent (21, 21) by complex-step differentiation of ``residual``: the
    reference for ``tangent`` (exact to round-off, 21 complex residual evaluations, ~70x the
    residual's cost).

    Column k is Im R(state + i h e_k)/h; position/tangent columns need only the force terms.
    """
    K = np.empty((NDOF, NDOF))
    xc = x.astype(np.complex128)
    qs = (q1, q2, q3)
    qc = (q1.astype(np.complex128), q2.astype(np.complex128), q3.astype(np.complex128))
    xoff = (0, -1, 3, 6, -1, 9, -1)  # offset in x of each 3-DOF group of the layout (-1: rotation)
    for k in range(NDOF):
        grp, c = k // 3, k % 3
        if xoff[grp] >= 0:
            xc[xoff[grp] + c] += 1j * CS_STEP
            col = _residual(xc, qc[0], qc[1], qc[2], l, jf, jm, g0, k0, cf, cm, False)
            xc[xoff[grp] + c] = x[xoff[grp] + c]
        else:
            node = 0 if grp == 1 else (1 if grp == 4 else 2)
            _left_perturb(qc[node], qs[node], c, CS_STEP)
            col = _residual(xc, qc[0], qc[1], qc[2], l, jf, jm, g0, k0, cf, cm, True)
            for j in range(4):
                qc[node][j] = qs[node][j]
        for i in range(NDOF):
            K[i, k] = col[i].imag / CS_STEP
    return K


# --- linker ------------------------------------------------------------------------------------

@njit(cache=True)
def link_gradient(pa, qa, pb, qb, Qa, Qb, shift, L0, cf, cm):
    """[f_a, m_a, f_b, m_b] (12,): spot forces (pN) and moments (pN um) = dU/d(spot variables)."""
    qLa = quat_mul(qa, Qa)
    qLb = quat_mul(qb, Qb)
    d = (pb[0] + shift[0] - pa[0], pb[1] + shift[1] - pa[1], pb[2] + shift[2] - pa[2])
    psi = V.rel_rotvec(qLa, qLb)
    half = V.scale(0.5, psi)
    rho = V.scale(1.0 / L0, V.qrot_t(qLa, d))
    gam = V.rot_t(half, rho)
    F = (cf[0] * (gam[0] - 1.0), cf[1] * gam[1], cf[2] * gam[2])
    M = (cm[0] * psi[0] / L0, cm[1] * psi[1] / L0, cm[2] * psi[2] / L0)
    RF = V.rot(half, F)
    f = V.qrot(qLa, RF)
    G = V.axpy(0.5 * L0, V.tmv_t(half, V.cross(RF, rho)), M)
    w = V.qrot(qLa, V.tinv_t(psi, G))
    ma = V.sub(V.cross(f, d), w)
    out = np.zeros(12) + 0.0 * f[0]
    for i in range(3):
        out[i] = -f[i]
        out[3 + i] = ma[i]
        out[6 + i] = f[i]
        out[9 + i] = w[i]
    return out


@njit(cache=True)
def link_stiffness_complex_step(pa, qa, pb, qb, Qa, Qb, shift, L0, cf, cm):
    """K_l (12, 12) = d gradient / d(p_a, theta_a, p_b, theta_b), complex step (multiplicative on
    q): the reference for the analytic ``link_stiffness``."""
    K = np.empty((12, 12))
    pac = pa.astype(np.complex128)
    pbc = pb.astype(np.complex128)
    qac = qa.astype(np.complex128)
    qbc = qb.astype(np.complex128)
    Qac = Qa.astype(np.complex128)
    Qbc = Qb.astype(np.complex128)
    for k in range(12):
        p1, q1, p2, q2 = pac.copy(), qac, pbc.copy(), qbc
        block, c = k // 3, k % 3
        if block == 0:
            p1[c] += 1j * CS
        elif block == 2:
            p2[c] += 1j * CS
        else:
            v = np.zeros(3, dtype=np.complex128)
            v[c] = 1j * CS
            if block == 1:
                q1 = quat_mul(quat_from_rotvec(v), qac)
            else:
                q2 = quat_mul(quat_from_rotvec(v), qbc)
        col = link_gradient(p1, q1, p2, q2, Qac, Qbc, shift, L0, cf, cm)
        for i in range(12):
            K[i, k] = col[i].imag / CS
    return K


@njit(cache=True)
def rotation_interp_t(q1, q2, q3, xi, m):
    """Itilde(xi)^T m (9,) for [th1, th2, th3] with tuple kernels (complex-step safe)."""
    p1 = V.rel_rotvec(q3, q1)
    p2 = V.rel_rotvec(q3, q2)
    L1, L2, _, _ = hk.lagrange3(xi)
    psi = V.axpy(L1, p1, V.scale(L2, p2))
    u = V.tmv_t(psi, V.qrot_t(q3, (m[0], m[1], m[2])))  # T(Psi)^T Lambda_3^T m
    a = V.qrot(q3, V.tinv_t(p1, u))
    b = V.qrot(q3, V.tinv_t(p2, u))
    out = np.zeros(9) + 0.0 * a[0]
    for i in range(3):
        out[i] = L1 * a[i]
        out[3 + i] = L2 * b[i]
        out[6 + i] = m[i] - L1 * a[i] - L2 * b[i]
    return out


@njit(cache=True)
def rotation_interp_matrix(q1, q2, q3, xi):
    """Itilde (3, 9): columns are Itilde applied to unit nodal rotations."""
    out = np.empty((3, 9))
    for j in range(3):
        e = np.zeros(3)
        e[j] = 1.0
        col = rotation_interp_t(q1, q2, q3, xi, e)  # row j of Itilde
        for k in range(9):
            out[j, k] = col[k]
    return out


@njit(cache=True)
def interp_moment_stiffness(q1, q2, q3, xi, m):
    """d(Itilde^T m)/d(th1, th2, th3) at fixed m (9, 9), complex step."""
    K = np.empty((9, 9))
    x = np.zeros(12)
    mc = m.astype(np.complex128)
    for c in range(9):
        k = (hk.TH1, hk.TH2, hk.TH3)[c // 3] + c % 3
        _, a1, a2, a3 = _perturbed(x, q1, q2, q3, k, CS)
        col = rotation_interp_t(a1, a2, a3, xi, mc)
        for i in range(9):
            K[i, c] = col[i].imag / CS
    return K


@njit(cache=True)
def _b_matrix(x, q1, q2, q3, l, xi):
    """B (6, 21): [dp; dtheta] of a spot against the 21 element DOFs."""
    B = np.zeros((6, 21))
    n = hk.hermite(xi)
    h = 0.5 * l
    coef = (n[0], h * n[1], n[2], h * n[3])
    for a in range(4):
        for i in range(3):
            B[i, POS[3 * a + i]] = coef[a]
    It = rotation_interp_matrix(q1, q2, q3, xi)
    for i in range(3):
        for k in range(9):
            B[3 + i, ROT[k]] = It[i, k]
    return B


@njit(cache=True)
def evaluate_links_reference(node_r, node_t, node_q, elem_nodes, elem_l, link_elem, link_xi, link_Q,
                             link_shift, link_L0, cf, cm, want_tangent):
    """Residual vectors (nl, 42) and tangents (nl, 42, 42) of all linkers on [element A, element B]
    DOFs, with complex-step K_l and interpolation stiffness: the reference for ``evaluate_links``
    (~7x slower)."""
    nl = link_elem.shape[0]
    res = np.zeros((nl, 42))
    kt = np.zeros((nl if want_tangent else 0, 42, 42))
    for k in range(nl):
        ps, qs, st = _spots_of_link(node_r, node_t, node_q, elem_nodes, elem_l, link_elem[k], link_xi[k])
        g = link_gradient(ps[0], qs[0], ps[1], qs[1], link_Q[k, 0], link_Q[k, 1], link_shift[k], link_L0[k], cf, cm)
        for s in range(2):
            x, q1, q2, q3, l = st[s]
            B = _b_matrix(x, q1, q2, q3, l, link_xi[k, s])
            for j in range(21):
                acc = 0.0
                for i in range(6):
                    acc += B[i, j] * g[6 * s + i]
                res[k, 21 * s + j] = acc
        if not want_tangent:
            continue
        Kl = link_stiffness_complex_step(ps[0], qs[0], ps[1], qs[1], link_Q[k, 0], link_Q[k, 1], link_shift[k], link_L0[k], cf, cm)
        Bf = np.zeros((12, 42))
        for s in range(2):
            x, q1, q2, q3, l = st[s]
            Bf[6 * s:6 * s + 6, 21 * s:21 * s + 21] = _b_matrix(x, q1, q2, q3, l, link_xi[k, s])
        kt[k] = Bf.T @ Kl @ Bf
        for s in range(2):
            x, q1, q2, q3, l = st[s]
            Kg = interp_moment_stiffness(q1, q2, q3, link_xi[k, s], g[6 * s + 3:6 * s + 6].copy())
            for i in range(9):
                for j in range(9):
                    kt[k, 21 * s + ROT[i], 21 * s + ROT[j]] += Kg[i, j]
    return res, kt


# --- drag --------------------------------------------------------------------------------------

@njit(cache=True)
def _spin_tangent_complex_step(q, qn, c, dt):
    """dm/dtheta of ``_spin_moment`` by complex steps of the left perturbation (the reference of
    ``_spin_tangent_into``; an independent derivation)."""
    K = np.empty((3, 3))
    qc = np.empty(4, dtype=np.complex128)
    for k in range(3):
        _left_perturb(qc, q, k, 1e-30)
        col = _spin_moment(qc, qn, c, dt)
        for j in range(3):
            K[j, k] = col[j].imag / 1e-30
    return K


# --- binding search ----------------------------------------------------------------------------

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

"""numba kernels of the Hermitian Simo-Reissner (HSR) element, over all elements of the type.

Kinematics (Meier, Grill, Wall, Popp 2018; see ``beamfem/elements/hsr.py`` for the layout):

* centreline ``r(xi) = N1 r1 + l/2 N2 t1 + N3 r2 + l/2 N4 t2`` (cubic Hermite, C1),
  ``r' = (dr/dxi) / J`` with ``J = |dX/dxi|`` of the reference curve;
* triad ``Lambda(xi) = Lambda_3 exp(Psi(xi))``, ``Psi = L1 Psi_1 + L2 Psi_2``,
  ``Psi_i = log(Lambda_3^T Lambda_i)`` (the middle node is the reference triad, so ``Psi_3 = 0``):
  Crisfield-Jelenic's objective, path-independent interpolation;
* strains ``Gamma = Lambda^T r' - Gamma_0`` (3-point Lobatto), ``K = T(Psi)^T Psi' - K_0``
  (3-point Gauss), resultants ``F = C_F Gamma``, ``M = C_M K``,
  energy ``Pi = 1/2 int (Gamma.C_F Gamma + K.C_M K) ds``.

The residual is the gradient of ``Pi`` with respect to position/tangent DOFs and *spatial* rotation
increments ``dtheta_i`` (``Lambda_i <- exp(skew(dtheta_i)) Lambda_i``).  It is computed through the
flat local variables ``rho = Lambda_3^T r'``, ``Psi_1``, ``Psi_2``:

* ``d rho = Lambda_3^T (dr' - dtheta_3 x r')``;
* ``d Psi_i = T(Psi_i)^{-1} Lambda_3^T (dtheta_i - dtheta_3)``;
* at a force point, ``dPi/d rho = R F`` and ``dPi/dPsi = T^T ((R F) x rho)`` with ``R = exp(Psi)``;
* at a moment point, ``dPi/dPsi' = T M`` and ``(dPi/dPsi)_j = Psi'.(dT[e_j] M)``.

The consistent tangent ``tangent`` is that residual's derivative written out by the chain rule
through the same flat variables (flat 18 x 18 Hessian from 6 x 6 point Hessians, then the linear
maps above and their derivatives at fixed gradient; see its docstring); its cost against the
residual's: docs/benchmarks.md, section 4.
It is tested against the complex-step derivative of the residual (``tests/oracles.py``:
``tangent_complex_step``, exact to round-off).  Both are exactly the derivative a Newton step with
multiplicative rotation updates needs (not symmetric away from equilibrium).
"""
import numpy as np
from numba import njit, prange

from beamfem import _rotations as V
from beamfem._parallel import twins
from beamfem._rotations import axpy, scale
from beamfem._rotations import (_c3, coef_bundle, mm3, mtv3, quat_from_rotvec, quat_mul, relative_rotvec,
                                rotmat_from_quat, rotmat_from_rotvec, tmat, tmat_inv)

# quadrature: force terms 3-point Lobatto, moment terms 3-point Gauss (see beamfem/quadrature.py)
XF = np.array([-1.0, 0.0, 1.0])
WF = np.array([1.0, 4.0, 1.0]) / 3.0
XM = np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)])
WM = np.array([5.0, 8.0, 5.0]) / 9.0

NDOF = 21
# local DOF offsets (4C order [d, theta, t] per boundary node, then the middle node's theta)
R1, TH1, T1, R2, TH2, T2, TH3 = 0, 3, 6, 9, 12, 15, 18
CS_STEP = 1e-30  # complex step: no subtraction, so any tiny step is exact to round-off


@njit(cache=True)
def hermite_into(n, d, xi, h, J):
    """The Hermite shape functions on [-1, 1] into n (4,) and their derivatives dN/dxi / J into d
    (4,), the tangent ones (N2, N4) times h: h = l/2 and J = ds/dxi for the physical tangent DOFs
    and arc-length derivatives, h = J = 1 for the bare functions (written into the given arrays:
    callers in loops run allocation-free)."""
    n[0] = (2.0 - 3.0 * xi + xi ** 3) / 4.0
    n[1] = h * (1.0 - xi - xi ** 2 + xi ** 3) / 4.0
    n[2] = (2.0 + 3.0 * xi - xi ** 3) / 4.0
    n[3] = h * (-1.0 - xi + xi ** 2 + xi ** 3) / 4.0
    d[0] = (-3.0 + 3.0 * xi ** 2) / (4.0 * J)
    d[1] = h * (-1.0 - 2.0 * xi + 3.0 * xi ** 2) / (4.0 * J)
    d[2] = -d[0]
    d[3] = h * (-1.0 + 2.0 * xi + 3.0 * xi ** 2) / (4.0 * J)


@njit(cache=True)
def hermite(xi):
    """Hermite shape functions N1..N4 on [-1, 1] (tangent ones without the l/2 factor)."""
    n, d = np.empty(4), np.empty(4)
    hermite_into(n, d, xi, 1.0, 1.0)
    return n


@njit(cache=True)
def hermite_d(xi):
    """dN/dxi of the Hermite shape functions."""
    n, d = np.empty(4), np.empty(4)
    hermite_into(n, d, xi, 1.0, 1.0)
    return d


@njit(cache=True)
def centreline(x, l, dn):
    """sum_a dn_a x_a with the l/2 factor on tangent DOFs; x = [r1, t1, r2, t2] (12,)."""
    h = 0.5 * l
    out = np.zeros(3, dtype=x.dtype)
    for i in range(3):
        out[i] = dn[0] * x[i] + h * dn[1] * x[3 + i] + dn[2] * x[6 + i] + h * dn[3] * x[9 + i]
    return out


@njit(cache=True)
def lagrange3(xi):
    """L1, L2 (end nodes) of the quadratic triad interpolation and their xi-derivatives."""
    return 0.5 * xi * (xi - 1.0), 0.5 * xi * (xi + 1.0), xi - 0.5, xi + 0.5


@njit(cache=True, forceinline=True)
def _centreline_t(x, l, d0, d1, d2, d3):
    """Tuple sum_a d_a x_a with the l/2 factor on tangent DOFs; x = [r1, t1, r2, t2]."""
    h = 0.5 * l
    return (d0 * x[0] + h * d1 * x[3] + d2 * x[6] + h * d3 * x[9],
            d0 * x[1] + h * d1 * x[4] + d2 * x[7] + h * d3 * x[10],
            d0 * x[2] + h * d1 * x[5] + d2 * x[8] + h * d3 * x[11])


@njit(cache=True)
def residual(x, q1, q2, q3, l, jf, jm, g0, k0, cf, cm):
    """Element residual (21,) = gradient of the elastic energy (see ``_residual``)."""
    return _residual(x, q1, q2, q3, l, jf, jm, g0, k0, cf, cm, True)


@njit(cache=True)
def _residual(x, q1, q2, q3, l, jf, jm, g0, k0, cf, cm, with_moments):
    """Element residual (21,) = gradient of the elastic energy (see module docstring).

    x: [r1, t1, r2, t2] (12,); q1, q2, q3: nodal quaternions (left, right, middle);
    l: reference length; jf, jm: reference Jacobians at force/moment points; g0, k0: reference
    strains (3, 3); cf = (EA, GA2, GA3), cm = (GIp, EI2, EI3).  Units: forces pN, moments pN um.
    Tuple arithmetic throughout (``beamfem._rotations``, tuple section): no heap allocation but the result.
    ``with_moments=False`` skips the curvature terms, which do not depend on x: the complex-step
    columns of position/tangent DOFs need only the force terms (their imaginary part is the same).
    """
    zc = 0.0 * x[0] * q1[0] * q2[0] * q3[0]  # zero of the promoted (real or complex) type
    res = np.zeros(NDOF) + zc
    psi1 = V.rel_rotvec(q3, q1)
    psi2 = V.rel_rotvec(q3, q2)
    G1 = (zc, zc, zc)
    G2 = (zc, zc, zc)
    R3 = (zc, zc, zc)
    h = 0.5 * l
    for g in range(3):  # force (Gamma) terms, Lobatto points
        xi = XF[g]
        J = jf[g]
        W = WF[g] * J
        d0 = (-3.0 + 3.0 * xi * xi) / (4.0 * J)
        d1 = (-1.0 - 2.0 * xi + 3.0 * xi * xi) / (4.0 * J)
        d2 = -d0
        d3 = (-1.0 + 2.0 * xi + 3.0 * xi * xi) / (4.0 * J)
        rp = _centreline_t(x, l, d0, d1, d2, d3)
        L1 = 0.5 * xi * (xi - 1.0)
        L2 = 0.5 * xi * (xi + 1.0)
        psi = axpy(L1, psi1, scale(L2, psi2))
        rho = V.qrot_t(q3, rp)
        gam = V.rot_t(psi, rho)
        F = (cf[0] * (gam[0] - g0[g, 0]), cf[1] * (gam[1] - g0[g, 1]), cf[2] * (gam[2] - g0[g, 2]))
        RF = V.rot(psi, F)
        f = V.qrot(q3, RF)
        for i in range(3):
            res[R1 + i] += W * d0 * f[i]
            res[T1 + i] += W * h * d1 * f[i]
            res[R2 + i] += W * d2 * f[i]
            res[T2 + i] += W * h * d3 * f[i]
        R3 = axpy(W, V.cross(f, rp), R3)
        gpsi = V.tmv_t(psi, V.cross(RF, rho))
        G1 = axpy(W * L1, gpsi, G1)
        G2 = axpy(W * L2, gpsi, G2)
    for g in range(3 if with_moments else 0):  # moment (K) terms, Gauss points
        xi = XM[g]
        J = jm[g]
        W = WM[g] * J
        L1 = 0.5 * xi * (xi - 1.0)
        L2 = 0.5 * xi * (xi + 1.0)
        dL1 = (xi - 0.5) / J
        dL2 = (xi + 0.5) / J
        psi = axpy(L1, psi1, scale(L2, psi2))
        psip = axpy(dL1, psi1, scale(dL2, psi2))
        kap = V.tmv_t(psi, psip)
        M = (cm[0] * (kap[0] - k0[g, 0]), cm[1] * (kap[1] - k0[g, 1]), cm[2] * (kap[2] - k0[g, 2]))
        TM = V.tmv(psi, M)
        gpsi = V.curvature_gradient(psi, psip, M)
        G1 = axpy(W * dL1, TM, axpy(W * L1, gpsi, G1))
        G2 = axpy(W * dL2, TM, axpy(W * L2, gpsi, G2))
    r1 = V.qrot(q3, V.tinv_t(psi1, G1))
    r2 = V.qrot(q3, V.tinv_t(psi2, G2))
    for i in range(3):
        res[TH1 + i] += r1[i]
        res[TH2 + i] += r2[i]
        res[TH3 + i] += R3[i] - r1[i] - r2[i]
    return res


# --- analytic consistent tangent -----------------------------------------------------------------
# The 21 DOFs in 3-blocks: positions/tangents r1, t1, r2, t2 -> blocks 0, 2, 3, 5; theta_1,
# theta_2 -> 1, 4; theta_3 -> 6.  In the flat variables z = (y_0..y_3, Psi_1, Psi_2) (y_a =
# Lambda_3^T x_a) the flat blocks sit at the same block positions 0..5, which lets the flat
# Hessian be assembled in place in the output array.
_YB = (0, 2, 3, 5)
_PB = (1, 4)


@njit(cache=True, forceinline=True)
def _blk(K, bi, bj):
    """The 3x3 block (bi, bj) of K as a 9-tuple."""
    i = 3 * bi
    j = 3 * bj
    return (K[i, j], K[i, j + 1], K[i, j + 2], K[i + 1, j], K[i + 1, j + 1], K[i + 1, j + 2],
            K[i + 2, j], K[i + 2, j + 1], K[i + 2, j + 2])


@njit(cache=True, forceinline=True)
def _blk_set(K, bi, bj, A):
    i = 3 * bi
    j = 3 * bj
    K[i, j], K[i, j + 1], K[i, j + 2] = A[0], A[1], A[2]
    K[i + 1, j], K[i + 1, j + 1], K[i + 1, j + 2] = A[3], A[4], A[5]
    K[i + 2, j], K[i + 2, j + 1], K[i + 2, j + 2] = A[6], A[7], A[8]


@njit(cache=True, forceinline=True)
def _blk_add(K, bi, bj, s, A):
    """K[block bi, bj] += s A."""
    i = 3 * bi
    j = 3 * bj
    K[i, j] += s * A[0]
    K[i, j + 1] += s * A[1]
    K[i, j + 2] += s * A[2]
    K[i + 1, j] += s * A[3]
    K[i + 1, j + 1] += s * A[4]
    K[i + 1, j + 2] += s * A[5]
    K[i + 2, j] += s * A[6]
    K[i + 2, j + 1] += s * A[7]
    K[i + 2, j + 2] += s * A[8]


@njit(cache=True, forceinline=True)
def _mul_skew(A, v):
    """A skew(v) (cheaper than a general product)."""
    return (A[1] * v[2] - A[2] * v[1], A[2] * v[0] - A[0] * v[2], A[0] * v[1] - A[1] * v[0],
            A[4] * v[2] - A[5] * v[1], A[5] * v[0] - A[3] * v[2], A[3] * v[1] - A[4] * v[0],
            A[7] * v[2] - A[8] * v[1], A[8] * v[0] - A[6] * v[2], A[6] * v[1] - A[7] * v[0])


@njit(cache=True, forceinline=True)
def _skew_mul(v, A):
    """skew(v) A: column-wise v x A[:, j]."""
    return (v[1] * A[6] - v[2] * A[3], v[1] * A[7] - v[2] * A[4], v[1] * A[8] - v[2] * A[5],
            v[2] * A[0] - v[0] * A[6], v[2] * A[1] - v[0] * A[7], v[2] * A[2] - v[0] * A[8],
            v[0] * A[3] - v[1] * A[0], v[0] * A[4] - v[1] * A[1], v[0] * A[5] - v[1] * A[2])


@njit(cache=True)
def tangent(x, q1, q2, q3, l, jf, jm, g0, k0, cf, cm):
    """Consistent element tangent (21, 21), analytic (same result as the complex-step oracle
    ``tests/oracles.py: tangent_complex_step`` to round-off; the costs of both: docs/benchmarks.md,
    section 4).  Column k = dR/dq_k, rotation DOFs as spatial increments
    ``Lambda_i <- exp(dtheta_i) Lambda_i``.

    With the flat variables z = (y_a = Lambda_3^T x_a, Psi_1, Psi_2) the energy is a function
    Pi(z) alone (frame invariance), and the local increments u_a = Lambda_3^T dx_a,
    w_i = Lambda_3^T dtheta_i give dz = B dq: ``dy_a = u_a + skew(y_a) w_3``,
    ``dPsi_i = T_i^{-1} (w_i - w_3)``.  The residual is Lambda (B^T grad Pi), hence

        K = Lambda [ B^T H B + d(B^T)[.] grad Pi - skew(residual_local) (theta_3 columns) ] Lambda^T,

    H = d^2 Pi/dz^2 (18 x 18) assembled from 6 x 6 point Hessians:

    * force point, in (rho, psi): gamma = R^T rho, F = C_F (gamma - Gamma_0), w = F x gamma;
      H_rho,rho = R C_F R^T, H_psi,rho = T^T (skew(R F) - skew(rho) H_rho,rho) =: Y,
      H_psi,psi = d(T w)/dpsi|_w + Y skew(rho) T;
    * moment point, in (psi, psi'): kappa = T^T psi', M = C_M (kappa - K_0), P = d(T^T psi')/dpsi;
      H_psi',psi' = T C_M T^T, H_psi',psi = d(T M)/dpsi|_M + T C_M P,
      H_psi,psi = P^T C_M P + d(P^T M)/dpsi|_M (the second derivative of T^T psi' contracted with
      M, written out in closed form with the coefficients' second derivatives).

    The geometric part: d(T_i^{-T} G_i)/dPsi_i = -T_i^{-T} d(T^T)[.] T_i^{-T} G_i, and the
    x_a x (.) and Lambda_3 dependences of the theta_3 row and columns.  Units as ``residual``.
    """
    K = np.empty((NDOF, NDOF))
    tangent_into(K, x, q1, q2, q3, l, jf, jm, g0, k0, cf, cm)
    return K


@njit(cache=True)
def tangent_into(K, x, q1, q2, q3, l, jf, jm, g0, k0, cf, cm):
    """``tangent`` written into K (21, 21) (e.g. a row of the (ne, 21, 21) output: no temporary)."""
    # g0, k0 stand in for the unused stresses and the flag is a run-time bool, not the literal
    # False: arrays and a flag of the mixed path's types, so that numba compiles the long
    # _tangent_core once for every path (a literal argument is a signature of its own)
    _tangent_core(K, x, q1, q2, q3, l, jf, jm, g0, k0, cf, cm, g0, k0, K.shape[0] < 0)


@njit(cache=True)
def _tangent_core(K, x, q1, q2, q3, l, jf, jm, g0, k0, cf, cm, sF, sM, given):
    K[:, :] = 0.0
    psi1 = V.rel_rotvec(q3, q1)
    psi2 = V.rel_rotvec(q3, q2)
    L3 = V.m_quat(q3)
    y0 = V.m_tvec(L3, (x[0], x[1], x[2]))
    y1 = V.m_tvec(L3, (x[3], x[4], x[5]))
    y2 = V.m_tvec(L3, (x[6], x[7], x[8]))
    y3 = V.m_tvec(L3, (x[9], x[10], x[11]))
    cfv = (cf[0], cf[1], cf[2])
    cmv = (cm[0], cm[1], cm[2])
    h = 0.5 * l
    z3 = (0.0, 0.0, 0.0)
    gy0, gy1, gy2, gy3, G1, G2 = z3, z3, z3, z3, z3, z3
    for g in range(3):  # force (Gamma) terms, Lobatto points
        xi = XF[g]
        J = jf[g]
        W = WF[g] * J
        # d rho / d y_a (the Hermite derivatives with the l/2 factor on tangents)
        e0 = (-3.0 + 3.0 * xi * xi) / (4.0 * J)
        e1 = h * (-1.0 - 2.0 * xi + 3.0 * xi * xi) / (4.0 * J)
        e3 = h * (-1.0 + 2.0 * xi + 3.0 * xi * xi) / (4.0 * J)
        cs = (e0, e1, -e0, e3)
        rho = axpy(e0, y0, axpy(e1, y1, axpy(-e0, y2, scale(e3, y3))))
        L1 = 0.5 * xi * (xi - 1.0)
        L2 = 0.5 * xi * (xi + 1.0)
        psi = axpy(L1, psi1, scale(L2, psi2))
        sn, a1, a2, da1, da2, _, _ = coef_bundle(V.dot(psi, psi))
        Rm = V.m_odd_even(psi, sn, a1)
        Tm = V.m_odd_even(psi, a1, a2)
        gam = V.m_tvec(Rm, rho)
        F = (cf[0] * (gam[0] - g0[g, 0]), cf[1] * (gam[1] - g0[g, 1]), cf[2] * (gam[2] - g0[g, 2]))
        if given:
            F = (sF[g, 0], sF[g, 1], sF[g, 2])
        RF = V.m_vec(Rm, F)
        w = V.cross(F, gam)
        gpsi = V.m_vec(Tm, w)  # dPi/dpsi = T (F x gamma)
        gy0 = axpy(W * e0, RF, gy0)
        gy1 = axpy(W * e1, RF, gy1)
        gy2 = axpy(-W * e0, RF, gy2)
        gy3 = axpy(W * e3, RF, gy3)
        G1 = axpy(W * L1, gpsi, G1)
        G2 = axpy(W * L2, gpsi, G2)
        Hrr = V.m_sandwich(Rm, cfv)
        for a in range(4):
            for b in range(4):
                _blk_add(K, _YB[a], _YB[b], W * cs[a] * cs[b], Hrr)
        if L1 == 0.0 and L2 == 0.0:
            continue  # the middle Lobatto point: psi = 0 there does not depend on Psi_i
        Y = V.m_tmul(Tm, V.m_sub(V.m_skew(RF), _skew_mul(rho, Hrr)))
        Yt = V.m_t(Y)
        Hpp = V.m_add(V.m_odd_even_dir(psi, w, a1, a2, da1, da2), V.m_mul(_mul_skew(Y, rho), Tm))
        Ls = (L1, L2)
        for i in range(2):
            if Ls[i] == 0.0:
                continue
            for a in range(4):
                _blk_add(K, _PB[i], _YB[a], W * Ls[i] * cs[a], Y)
                _blk_add(K, _YB[a], _PB[i], W * Ls[i] * cs[a], Yt)
            for j in range(2):
                _blk_add(K, _PB[i], _PB[j], W * Ls[i] * Ls[j], Hpp)
    for g in range(3):  # moment (K) terms, Gauss points
        xi = XM[g]
        J = jm[g]
        W = WM[g] * J
        L1 = 0.5 * xi * (xi - 1.0)
        L2 = 0.5 * xi * (xi + 1.0)
        dL1 = (xi - 0.5) / J
        dL2 = (xi + 0.5) / J
        psi = axpy(L1, psi1, scale(L2, psi2))
        p = axpy(dL1, psi1, scale(dL2, psi2))
        _, a1, a2, da1, da2, dda1, dda2 = coef_bundle(V.dot(psi, psi))
        Tm = V.m_odd_even(psi, a1, a2)
        kap = V.m_tvec(Tm, p)
        M = (cm[0] * (kap[0] - k0[g, 0]), cm[1] * (kap[1] - k0[g, 1]), cm[2] * (kap[2] - k0[g, 2]))
        if given:
            M = (sM[g, 0], sM[g, 1], sM[g, 2])
        TM = V.m_vec(Tm, M)
        P = V.m_odd_even_dir(psi, p, -a1, a2, -da1, da2)  # d(T^T psi')/dpsi
        gpsi = V.m_tvec(P, M)
        G1 = axpy(W * dL1, TM, axpy(W * L1, gpsi, G1))
        G2 = axpy(W * dL2, TM, axpy(W * L2, gpsi, G2))
        Hqq = V.m_sandwich(Tm, cmv)  # psi', psi'
        Hqp = V.m_add(V.m_odd_even_dir(psi, M, a1, a2, da1, da2), V.m_mul(V.m_diag_right(Tm, cmv), P))
        # d(P^T M)/dpsi at fixed M, psi' (see V.curvature_gradient for P^T M itself)
        pM = V.cross(psi, M)
        ppM = V.cross(psi, pM)
        t1 = V.cross(M, p)
        t2 = V.add(V.cross(pM, p), V.cross(M, V.cross(p, psi)))
        u = axpy(da1, t1, scale(da2, t2))
        s0 = da1 * V.dot(p, pM) + da2 * V.dot(p, ppM)
        s1 = dda1 * V.dot(p, pM) + dda2 * V.dot(p, ppM)
        spM = V.m_mul(V.m_skew(p), V.m_skew(M))
        Hpp = V.m_add(V.m_add(V.m_outer(u, psi), V.m_outer(psi, u)),
                      V.m_axpy(s1, V.m_outer(psi, psi),
                               V.m_axpy(a2, V.m_add(spM, V.m_t(spM)),
                                        V.m_add(V.m_eye(s0), V.m_sandwich(V.m_t(P), cmv)))))
        Hpq = V.m_t(Hqp)
        Ls = (L1, L2)
        dLs = (dL1, dL2)
        for i in range(2):
            for j in range(2):
                A = V.m_axpy(Ls[i] * Ls[j], Hpp, V.m_axpy(Ls[i] * dLs[j], Hpq,
                             V.m_axpy(dLs[i] * Ls[j], Hqp, V.m_axpy(dLs[i] * dLs[j], Hqq, V.m_eye(0.0)))))
                _blk_add(K, _PB[i], _PB[j], W, A)
    # dPsi_i = T_i^{-1} (w_i - w_3): Psi columns times T_i^{-1}, Psi rows times T_i^{-T}
    x1 = V.dot(psi1, psi1)
    x2 = V.dot(psi2, psi2)
    Ti1 = V.m_odd_even(psi1, -0.5, _c3(x1))
    Ti2 = V.m_odd_even(psi2, -0.5, _c3(x2))
    Tis = (Ti1, Ti2)
    for i in range(2):
        pb = _PB[i]
        for b in range(6):
            _blk_set(K, b, pb, V.m_mul(_blk(K, b, pb), Tis[i]))
        for b in range(6):
            _blk_set(K, pb, b, V.m_tmul(Tis[i], _blk(K, pb, b)))
    # blocks of theta_1, theta_2, theta_3 as run-time int64: literal ints would give each block
    # a compiled signature of the block helpers of its own
    th1, th2, th3 = np.int64(1), np.int64(4), np.int64(6)
    # theta_3 row and column: dy_a = ... + skew(y_a) w_3, dPsi_i = ... - T_i^{-1} w_3
    ys = (y0, y1, y2, y3)
    Z = V.m_eye(0.0)
    for b in range(6):
        acc = V.m_sub(Z, V.m_add(_blk(K, b, th1), _blk(K, b, th2)))
        for a in range(4):
            acc = V.m_add(acc, _mul_skew(_blk(K, b, _YB[a]), ys[a]))
        _blk_set(K, b, th3, acc)
    for b in range(7):
        acc = V.m_sub(Z, V.m_add(_blk(K, th1, b), _blk(K, th2, b)))
        for a in range(4):
            acc = V.m_sub(acc, _skew_mul(ys[a], _blk(K, _YB[a], b)))
        _blk_set(K, th3, b, acc)
    # geometric terms at fixed grad Pi
    gh1 = V.m_tvec(Ti1, G1)  # T_i^{-T} G_i: the local theta_i residuals
    gh2 = V.m_tvec(Ti2, G2)
    ghs = (gh1, gh2)
    psis = (psi1, psi2)
    xs = (x1, x2)
    for i in range(2):
        _, b1, b2, db1, db2, _, _ = coef_bundle(xs[i])
        D = V.m_mul(V.m_tmul(Tis[i], V.m_odd_even_dir(psis[i], ghs[i], -b1, b2, -db1, db2)), Tis[i])
        pb = _PB[i]
        _blk_add(K, pb, pb, -1.0, D)
        _blk_add(K, pb, th3, 1.0, D)
        _blk_add(K, th3, pb, 1.0, D)
        _blk_add(K, th3, th3, -1.0, D)
    gys = (gy0, gy1, gy2, gy3)
    r3 = V.sub(z3, V.add(gh1, gh2))
    for a in range(4):
        S = V.m_skew(gys[a])
        _blk_add(K, th3, _YB[a], 1.0, S)
        _blk_add(K, th3, th3, 1.0, _mul_skew(S, ys[a]))
        _blk_add(K, _YB[a], th3, -1.0, S)  # d Lambda_3 [.] of the position residual
        r3 = V.add(r3, V.cross(gys[a], ys[a]))
    _blk_add(K, th1, th3, -1.0, V.m_skew(gh1))
    _blk_add(K, th2, th3, -1.0, V.m_skew(gh2))
    _blk_add(K, th3, th3, -1.0, V.m_skew(r3))
    # back to spatial components: every block K_b <- Lambda_3 K_b Lambda_3^T
    for bi in range(7):
        for bj in range(7):
            _blk_set(K, bi, bj, V.m_mult(V.m_mul(L3, _blk(K, bi, bj)), L3))


@njit(cache=True)
def gather(node_r, node_t, node_q, nodes):
    """Element state from global nodal arrays; nodes = (left, right, middle) node indices."""
    x = np.empty(12)
    x[0:3] = node_r[nodes[0]]
    x[3:6] = node_t[nodes[0]]
    x[6:9] = node_r[nodes[1]]
    x[9:12] = node_t[nodes[1]]
    return x, node_q[nodes[0]], node_q[nodes[1]], node_q[nodes[2]]


# the element loops' size from which they run on the threads (docs/benchmarks.md, section 22)
PARALLEL_MIN_ELEMENTS = 256


def _no_stresses():
    """Typed stand-ins for the stresses of the ordinary tangent (never read): the ordinary and the
    mixed path then share one compiled kernel (each signature of ``_tangent_core`` is a cold
    compilation of its own: docs/benchmarks.md, section 12)."""
    return np.zeros((1, 3, 3)), np.zeros((1, 3, 3))


def evaluate_all(node_r, node_t, node_q, elem_nodes, l, jf, jm, g0, k0, cf, cm, want_tangent):
    """Residuals (ne, 21) and, if asked, tangents (ne, 21, 21) of all HSR elements."""
    sF, sM = _no_stresses()
    return _evaluate(node_r, node_t, node_q, elem_nodes, l, jf, jm, g0, k0, cf, cm, bool(want_tangent), sF, sM,
                     False)


def evaluate_mixed_all(node_r, node_t, node_q, elem_nodes, l, jf, jm, g0, k0, cf, cm, sF, sM):
    """Residuals (ne, 21) and tangents (ne, 21, 21) with the tangents' stresses given (sF, sM
    (ne, 3, 3) at the force and moment points; ``_tangent_core`` with ``given``); the residuals are the
    ordinary ones (stresses from the strains)."""
    sF = np.ascontiguousarray(sF, dtype=np.float64)
    sM = np.ascontiguousarray(sM, dtype=np.float64)
    return _evaluate(node_r, node_t, node_q, elem_nodes, l, jf, jm, g0, k0, cf, cm, True, sF, sM, True)


def _evaluate(node_r, node_t, node_q, elem_nodes, l, jf, jm, g0, k0, cf, cm, want_tangent, sF, sM, given):
    kern = _evaluate_loop.pick(elem_nodes.shape[0])
    return kern(node_r, node_t, node_q, elem_nodes, l, jf, jm, g0, k0, cf, cm, want_tangent, sF, sM, given)


@njit(cache=True)
def _evaluate_one(e, res, kt, node_r, node_t, node_q, elem_nodes, l, jf, jm, g0, k0, cf, cm, want_tangent,
                  sF, sM, given):
    """Element e's residual, and its tangent if asked: ordinary, or with the stresses sF[e], sM[e]
    if ``given`` (sF, sM are stand-ins of one row otherwise)."""
    x, q1, q2, q3 = gather(node_r, node_t, node_q, elem_nodes[e])
    res[e] = residual(x, q1, q2, q3, l[e], jf[e], jm[e], g0[e], k0[e], cf[e], cm[e])
    if want_tangent:
        i = e if given else 0
        _tangent_core(kt[e], x, q1, q2, q3, l[e], jf[e], jm[e], g0[e], k0[e], cf[e], cm[e], sF[i], sM[i], given)


@twins(PARALLEL_MIN_ELEMENTS)
def _evaluate_loop(node_r, node_t, node_q, elem_nodes, l, jf, jm, g0, k0, cf, cm, want_tangent, sF, sM, given):
    ne = elem_nodes.shape[0]
    res = np.empty((ne, NDOF))
    kt = np.empty((ne if want_tangent else 0, NDOF, NDOF))
    for e in prange(ne):
        # int64 index: one signature of _evaluate_one for both forms (a parallel prange gives uint64)
        _evaluate_one(np.int64(e), res, kt, node_r, node_t, node_q, elem_nodes, l, jf, jm, g0, k0, cf, cm,
                      want_tangent, sF, sM, given)
    return res, kt


def strains_all(node_r, node_t, node_q, elem_nodes, l, jf, jm):
    """Gamma (ne, 3, 3) at the force points and K (ne, 3, 3) at the moment points, called twice per
    mixed Newton update and once at the stress-free state for Gamma_0, K_0 (``hsr.build``): in the
    residual's tuple arithmetic, no small arrays per element (its cost against the array form
    ``tests/oracles.py: reference_strains``: docs/benchmarks.md, section 4); on the threads from
    PARALLEL_MIN_ELEMENTS on."""
    ne = elem_nodes.shape[0]
    G = np.empty((ne, 3, 3))
    Kp = np.empty((ne, 3, 3))
    _strains_loop.pick(ne)(node_r, node_t, node_q, elem_nodes, l, jf, jm, G, Kp)
    return G, Kp


@njit(cache=True)
def _strains_one(e, node_r, node_t, node_q, elem_nodes, l, jf, jm, G, Kp):
    """Element e's strains into G[e], Kp[e]: Gamma = Lambda^T r' at the force points, K = T^T Psi' at
    the moment points, in the residual's tuple arithmetic (no heap allocation but the gathered
    state)."""
    x, q1, q2, q3 = gather(node_r, node_t, node_q, elem_nodes[e])
    psi1 = V.rel_rotvec(q3, q1)
    psi2 = V.rel_rotvec(q3, q2)
    le = l[e]
    for g in range(3):  # Gamma = Lambda^T r' at the force (Lobatto) points
        xi = XF[g]
        J = jf[e, g]
        d0 = (-3.0 + 3.0 * xi * xi) / (4.0 * J)
        d1 = (-1.0 - 2.0 * xi + 3.0 * xi * xi) / (4.0 * J)
        d3 = (-1.0 + 2.0 * xi + 3.0 * xi * xi) / (4.0 * J)
        rp = _centreline_t(x, le, d0, d1, -d0, d3)
        psi = axpy(0.5 * xi * (xi - 1.0), psi1, scale(0.5 * xi * (xi + 1.0), psi2))
        gam = V.rot_t(psi, V.qrot_t(q3, rp))
        for i in range(3):
            G[e, g, i] = gam[i]
    for g in range(3):  # K = T(psi)^T psi' at the moment (Gauss) points
        xi = XM[g]
        J = jm[e, g]
        psi = axpy(0.5 * xi * (xi - 1.0), psi1, scale(0.5 * xi * (xi + 1.0), psi2))
        psip = axpy((xi - 0.5) / J, psi1, scale((xi + 0.5) / J, psi2))
        kap = V.tmv_t(psi, psip)
        for i in range(3):
            Kp[e, g, i] = kap[i]


@twins(PARALLEL_MIN_ELEMENTS)
def _strains_loop(node_r, node_t, node_q, elem_nodes, l, jf, jm, G, Kp):
    for e in prange(elem_nodes.shape[0]):
        # int64 index: one signature of _strains_one for both forms (a parallel prange gives uint64)
        _strains_one(np.int64(e), node_r, node_t, node_q, elem_nodes, l, jf, jm, G, Kp)


@njit(cache=True)
def point_state(x, q1, q2, q3, l, xi, J):
    """Position r, unit-free r' (per reference arc length) and triad Lambda at element parameter xi."""
    r = centreline(x, l, hermite(xi))
    rp = centreline(x, l, hermite_d(xi) / J)
    L1, L2, _, _ = lagrange3(xi)
    lam = mm3(rotmat_from_quat(q3), rotmat_from_rotvec(L1 * relative_rotvec(q3, q1)
                                                         + L2 * relative_rotvec(q3, q2)))
    return r, rp, lam


@njit(cache=True)
def rotation_interp(q1, q2, q3, xi):
    """Generalised rotation interpolation Itilde (3, 9): dtheta(xi) = Itilde [dth1, dth2, dth3].

    dtheta(xi) = dth3 + Lambda_3 T(Psi(xi)) sum_i L_i T(Psi_i)^{-1} Lambda_3^T (dth_i - dth3).
    """
    lam3 = rotmat_from_quat(q3)
    psi1 = relative_rotvec(q3, q1)
    psi2 = relative_rotvec(q3, q2)
    L1, L2, _, _ = lagrange3(xi)
    A = mm3(lam3, tmat(L1 * psi1 + L2 * psi2))
    lam3t = lam3.T.copy()
    B1 = L1 * mm3(mm3(A, tmat_inv(psi1)), lam3t)
    B2 = L2 * mm3(mm3(A, tmat_inv(psi2)), lam3t)
    out = np.zeros((3, 9)) + 0.0 * B1[0, 0]
    out[:, 0:3] = B1
    out[:, 3:6] = B2
    out[:, 6:9] = -B1 - B2
    for i in range(3):
        out[i, 6 + i] += 1.0
    return out


@njit(cache=True)
def moment_load(q1, q2, q3, xi, m):
    """Work-conjugate nodal moments (9,) = Itilde(xi)^T m of a spatial moment m at xi."""
    it = rotation_interp(q1, q2, q3, xi)
    out = np.zeros(9) + 0.0 * it[0, 0]
    for j in range(9):
        out[j] = it[0, j] * m[0] + it[1, j] * m[1] + it[2, j] * m[2]
    return out


@njit(cache=True)
def _perturbed(x, q1, q2, q3, k, hstep):
    """Complex copies of the element state with DOF k perturbed by i*hstep."""
    xc = x.astype(np.complex128)
    qc1 = q1.astype(np.complex128)
    qc2 = q2.astype(np.complex128)
    qc3 = q3.astype(np.complex128)
    rot = -1
    node = 0
    if k < TH1:
        xc[k] += 1j * hstep
    elif k < T1:
        rot = k - TH1
        node = 1
    elif k < R2:
        xc[3 + k - T1] += 1j * hstep
    elif k < TH2:
        xc[6 + k - R2] += 1j * hstep
    elif k < T2:
        rot = k - TH2
        node = 2
    elif k < TH3:
        xc[9 + k - T2] += 1j * hstep
    else:
        rot = k - TH3
        node = 3
    if rot >= 0:
        v = np.zeros(3, dtype=np.complex128)
        v[rot] = 1j * hstep
        dq = quat_from_rotvec(v)
        if node == 1:
            qc1 = quat_mul(dq, qc1)
        elif node == 2:
            qc2 = quat_mul(dq, qc2)
        else:
            qc3 = quat_mul(dq, qc3)
    return xc, qc1, qc2, qc3


@njit(cache=True)
def moment_load_tangent(q1, q2, q3, xi, m):
    """d(Itilde^T m)/d(dtheta_1, dtheta_2, dtheta_3) (9, 9) by complex step (dead moment)."""
    K = np.empty((9, 9))
    x = np.zeros(12)
    for c in range(9):
        k = (TH1, TH2, TH3)[c // 3] + c % 3
        _, qc1, qc2, qc3 = _perturbed(x, q1, q2, q3, k, CS_STEP)
        col = moment_load(qc1, qc2, qc3, xi, m.astype(np.complex128))
        for i in range(9):
            K[i, c] = col[i].imag / CS_STEP
    return K


@njit(cache=True)
def strains_at(x, q1, q2, q3, l, xi, J):
    """Raw strain measures at xi: (Lambda^T r', T(Psi)^T Psi') (subtract the reference's)."""
    lam3 = rotmat_from_quat(q3)
    psi1 = relative_rotvec(q3, q1)
    psi2 = relative_rotvec(q3, q2)
    L1, L2, dL1, dL2 = lagrange3(xi)
    psi = L1 * psi1 + L2 * psi2
    rp = centreline(x, l, hermite_d(xi) / J)
    gam = mtv3(rotmat_from_rotvec(psi), mtv3(lam3, rp))
    kap = mtv3(tmat(psi), (dL1 * psi1 + dL2 * psi2) / J)
    return gam, kap

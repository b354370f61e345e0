"""numba kernels of viscous drag and thermal forces on HSR elements (all elements at once).

Translational drag (Cyron & Wall 2012), per unit length, 4-point Gauss on each element:
``f_v = Z (r - r_n)/dt``, ``Z = g_perp I + (g_par - g_perp) e e^T`` with ``e = r'/|r'|``; nodal forces
``F = int H^T f_v ds`` on [r1, t1, r2, t2] (H the Hermite matrix, tangent columns times l/2).
Tangent: ``int H^T [Z H/dt + dZ/dr' . v dH] ds`` with ``v = (r - r_n)/dt`` and
``d(Z v)/dr' = (g_par - g_perp) (e v^T + (e.v) I)(I - e e^T)/|r'|``.

Thermal forces: per Gauss point ``f_g = S xi_g``, ``S = sqrt(g_perp) I + (sqrt(g_par) - sqrt(g_perp)) e e^T``
(so ``S S^T = Z`` exactly), ``xi_g ~ N(0, (2 kT/dt) I)``, nodal ``F += H_g^T f_g sqrt(w_g J_g)``; then
``E[F F^T] = (2kT/dt) int H^T Z H ds``, the damping matrix with the same rule (discrete
fluctuation-dissipation).  We use the unit tangent e in Z and S where 4C uses the unnormalised r'
(a difference of the order of the axial strain, ~1e-4 here) so that S S^T = Z holds exactly.

Rotational drag, lumped on the triad nodes (our choice; 4C integrates it at Gauss points):
``m_i = c_i (g1 g1^T) omega_i``, ``omega_i = log(Lambda_i Lambda_{i,n}^T)/dt``, ``c_i = g_rot int L_i ds``
(l/6 per adjacent element for boundary nodes, 2l/3 for middle nodes).
"""
import numpy as np
from numba import njit, prange

from beamfem import _rotations as V
from beamfem import quadrature
from beamfem._parallel import twins
from beamfem.elements._hsr_kernels import hermite_into

XD, WD = quadrature.rule("damping")  # the thermal forces' rule too: the discrete FDT needs one


@njit(cache=True)
def _hermite_rows(xi, l, J):
    """Shape values n (4,) and arc-length derivatives d (4,), tangent ones scaled by l/2
    (``hermite_into``), in new arrays."""
    n = np.empty(4)
    d = np.empty(4)
    hermite_into(n, d, xi, 0.5 * l, J)
    return n, d


@njit(cache=True)
def _comb(x, c):
    """sum_a c_a x_a over the 4 nodal 3-vectors of x (12,)."""
    return (c[0] * x[0] + c[1] * x[3] + c[2] * x[6] + c[3] * x[9],
            c[0] * x[1] + c[1] * x[4] + c[2] * x[7] + c[3] * x[10],
            c[0] * x[2] + c[1] * x[5] + c[2] * x[8] + c[3] * x[11])


@njit(cache=True)
def _scratch():
    """Work arrays of ``_drag_into``: shape rows n, d (4,) and 3x3 Zm, Dm, P."""
    return np.empty(4), np.empty(4), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))


@njit(cache=True)
def _drag_into(f, K, x, xn, l, jd, gpar, gperp, dt, want_tangent, n, d, Zm, Dm, P):
    """Drag forces f (12,) on [r1, t1, r2, t2] and, if asked, their tangent K (12, 12) of one
    element, both overwritten; n, d, Zm, Dm, P: work arrays (``_scratch``)."""
    f[:] = 0.0
    if want_tangent:
        K[:, :] = 0.0
    dg = gpar - gperp
    for g in range(4):
        hermite_into(n, d, XD[g], 0.5 * l, jd[g])
        W = WD[g] * jd[g]
        r = _comb(x, n)
        rn = _comb(xn, n)
        rp = _comb(x, d)
        a = np.sqrt(V.dot(rp, rp))
        e = V.scale(1.0 / a, rp)
        v = V.scale(1.0 / dt, V.sub(r, rn))
        ev = V.dot(e, v)
        fv = V.axpy(dg * ev, e, V.scale(gperp, v))
        for A in range(4):
            for i in range(3):
                f[3 * A + i] += W * n[A] * fv[i]
        if not want_tangent:
            continue
        # Zm = Z/dt (d fv / d r) and Dm = d fv / d r' = dg (e v^T + (e.v) I)(I - e e^T)/a
        for i in range(3):
            for j in range(3):
                Zm[i, j] = (gperp * (i == j) + dg * e[i] * e[j]) / dt
                P[i, j] = (i == j) - e[i] * e[j]
        for i in range(3):
            for j in range(3):
                s = 0.0
                for k in range(3):
                    s += (e[i] * v[k] + ev * (i == k)) * P[k, j]
                Dm[i, j] = dg * s / a
        for A in range(4):
            for B in range(4):
                cz = W * n[A] * n[B]
                cd = W * n[A] * d[B]
                for i in range(3):
                    for j in range(3):
                        K[3 * A + i, 3 * B + j] += cz * Zm[i, j] + cd * Dm[i, j]


@njit(cache=True)
def translational_drag(x, xn, l, jd, gpar, gperp, dt, want_tangent):
    """Drag forces (12,) on [r1, t1, r2, t2] and their tangent (12, 12) for one element."""
    f = np.empty(12)
    K = np.empty((12, 12))
    n, d, Zm, Dm, P = _scratch()
    _drag_into(f, K, x, xn, l, jd, gpar, gperp, dt, want_tangent, n, d, Zm, Dm, P)
    if not want_tangent:
        K[:, :] = 0.0
    return f, K


@njit(cache=True)
def damping_matrix(x, l, jd, gpar, gperp):
    """C_h = int H^T Z H ds (12, 12), the matrix of the fluctuation-dissipation relation."""
    C = np.zeros((12, 12))
    for g in range(4):
        n, d = _hermite_rows(XD[g], l, jd[g])
        rp = _comb(x, d)
        a = np.sqrt(V.dot(rp, rp))
        e = V.scale(1.0 / a, rp)
        W = WD[g] * jd[g]
        for A in range(4):
            for B in range(4):
                for i in range(3):
                    for j in range(3):
                        C[3 * A + i, 3 * B + j] += W * n[A] * n[B] * (gperp * (i == j) + (gpar - gperp) * e[i] * e[j])
    return C


@njit(cache=True)
def thermal_forces(x, l, jd, gpar, gperp, xi):
    """Nodal thermal forces (12,) from standard normals xi (4, 3) scaled by the caller to sqrt(2kT/dt)."""
    f = np.zeros(12)
    sp = np.sqrt(gperp)
    ds = np.sqrt(gpar) - sp
    for g in range(4):
        n, d = _hermite_rows(XD[g], l, jd[g])
        rp = _comb(x, d)
        a = np.sqrt(V.dot(rp, rp))
        e = V.scale(1.0 / a, rp)
        z = (xi[g, 0], xi[g, 1], xi[g, 2])
        fs = V.axpy(ds * V.dot(e, z), e, V.scale(sp, z))
        c = np.sqrt(WD[g] * jd[g])
        for A in range(4):
            for i in range(3):
                f[3 * A + i] += c * n[A] * fs[i]
    return f


@njit(cache=True)
def _spin_moment(q, qn, c, dt):
    """m = c (g1.omega) g1 / dt with omega = log(Lambda Lambda_n^T) = Lambda_n log(Lambda_n^T Lambda)."""
    w = V.qrot(qn, V.rel_rotvec(qn, q))
    g1 = (1.0 - 2.0 * (q[2] * q[2] + q[3] * q[3]), 2.0 * (q[1] * q[2] + q[0] * q[3]),
          2.0 * (q[1] * q[3] - q[0] * q[2]))
    return V.scale(c * V.dot(g1, w) / dt, g1)


# the drag loops' size (nodes or elements) from which they run on the threads
# (docs/benchmarks.md, section 22)
PARALLEL_MIN = 256


def rotational_drag_all(node_q, node_qn, coef, dt, want_tangent):
    """Lumped spin drag moments (nn, 3) and their 3x3 tangents (closed form) of all triad nodes."""
    nn = node_q.shape[0]
    m = np.empty((nn, 3))
    K = np.zeros((nn if want_tangent else 0, 3, 3))
    _rotational_loop.pick(nn)(node_q, node_qn, coef, dt, want_tangent, m, K)
    return m, K


# the drag loops run over this many contiguous ranges (each with its own work arrays, allocated
# once per range instead of once per element or node); the serial form walks them in turn
N_RANGES = 16


@njit(cache=True)
def _spin_tangent_into(K, q, qn, c, dt):
    """K (3, 3) = dm/dtheta of ``_spin_moment`` for the spatial rotation increment theta
    (Lambda <- exp(theta^) Lambda), in closed form: with w = log(Lambda Lambda_n^T),
    dg1 = theta x g1 and dw = T(w)^{-1} theta (T the left Jacobian),
    ``K = (c/dt) [g1 (g1 x w + T(w)^{-T} g1)^T - (g1.w) skew(g1)]``
    (tested against the complex-step derivative ``tests/oracles.py: _spin_tangent_complex_step``)."""
    w = V.qrot(qn, V.rel_rotvec(qn, q))
    g1 = (1.0 - 2.0 * (q[2] * q[2] + q[3] * q[3]), 2.0 * (q[1] * q[2] + q[0] * q[3]),
          2.0 * (q[1] * q[3] - q[0] * q[2]))
    a = V.add(V.cross(g1, w), V.tinv_t(w, g1))
    s = c / dt
    gw = V.dot(g1, w)
    for j in range(3):
        for k in range(3):
            K[j, k] = s * g1[j] * a[k]
    K[0, 1] += s * gw * g1[2]
    K[0, 2] -= s * gw * g1[1]
    K[1, 0] -= s * gw * g1[2]
    K[1, 2] += s * gw * g1[0]
    K[2, 0] += s * gw * g1[1]
    K[2, 1] -= s * gw * g1[0]


@njit(cache=True)
def _rotational_range(lo, hi, node_q, node_qn, coef, dt, want_tangent, m, K):
    for i in range(lo, hi):
        mi = _spin_moment(node_q[i], node_qn[i], coef[i], dt)
        m[i, 0], m[i, 1], m[i, 2] = mi[0], mi[1], mi[2]
        if want_tangent and coef[i] > 0.0:
            _spin_tangent_into(K[i], node_q[i], node_qn[i], coef[i], dt)


@twins(PARALLEL_MIN)
def _rotational_loop(node_q, node_qn, coef, dt, want_tangent, m, K):
    nn = node_q.shape[0]
    for c in prange(N_RANGES):
        _rotational_range((c * nn) // N_RANGES, ((c + 1) * nn) // N_RANGES, node_q, node_qn, coef, dt,
                          want_tangent, m, K)




def translational_drag_all(node_r, node_t, node_rn, node_tn, elem_nodes, l, jd, gpar, gperp, dt, want_tangent):
    """Translational drag forces (ne, 12) and tangents (ne, 12, 12) of all elements."""
    ne = elem_nodes.shape[0]
    f = np.empty((ne, 12))
    K = np.empty((ne if want_tangent else 0, 12, 12))
    kern = _translational_loop.pick(ne)
    kern(node_r, node_t, node_rn, node_tn, elem_nodes, l, jd, gpar, gperp, dt, want_tangent, f, K)
    return f, K


@njit(cache=True)
def _gather_into(x, node_r, node_t, nodes):
    """x (12,) <- [r1, t1, r2, t2] of an element's end nodes."""
    x[0:3] = node_r[nodes[0]]
    x[3:6] = node_t[nodes[0]]
    x[6:9] = node_r[nodes[1]]
    x[9:12] = node_t[nodes[1]]


@njit(cache=True)
def gather_x(node_r, node_t, nodes):
    """``_gather_into`` into a new array."""
    x = np.empty(12)
    _gather_into(x, node_r, node_t, nodes)
    return x


@njit(cache=True)
def _translational_range(lo, hi, node_r, node_t, node_rn, node_tn, elem_nodes, l, jd, gpar, gperp, dt,
                         want_tangent, f, K):
    """Elements lo..hi-1 of ``translational_drag_all``, with one set of work arrays."""
    x = np.empty(12)
    xn = np.empty(12)
    Kd = np.empty((12, 12))  # stands in for K[e] when no tangent is asked (K has no rows then)
    n, d, Zm, Dm, P = _scratch()
    for e in range(lo, hi):
        _gather_into(x, node_r, node_t, elem_nodes[e])
        _gather_into(xn, node_rn, node_tn, elem_nodes[e])
        Ke = K[e] if want_tangent else Kd
        _drag_into(f[e], Ke, x, xn, l[e], jd[e], gpar, gperp, dt, want_tangent, n, d, Zm, Dm, P)


@twins(PARALLEL_MIN)
def _translational_loop(node_r, node_t, node_rn, node_tn, elem_nodes, l, jd, gpar, gperp, dt, want_tangent, f, K):
    ne = elem_nodes.shape[0]
    for c in prange(N_RANGES):
        _translational_range((c * ne) // N_RANGES, ((c + 1) * ne) // N_RANGES, node_r, node_t, node_rn, node_tn,
                             elem_nodes, l, jd, gpar, gperp, dt, want_tangent, f, K)


@njit(cache=True)
def thermal_forces_all(node_r, node_t, elem_nodes, l, jd, gpar, gperp, xi):
    """xi (ne, 4, 3): already scaled normals; returns (ne, 12)."""
    ne = elem_nodes.shape[0]
    f = np.empty((ne, 12))
    for e in range(ne):
        f[e] = thermal_forces(gather_x(node_r, node_t, elem_nodes[e]), l[e], jd[e], gpar, gperp, xi[e])
    return f

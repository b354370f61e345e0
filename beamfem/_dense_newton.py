"""Compiled (numba) Newton + load stepping for small HSR-only structures, dense storage.

Why: for a 4-element cantilever (57 DOFs) one Newton iteration of the Python path
(``static.StaticProblem`` + ``newton.newton``) spends most of its time outside the element
kernels: load-vector rebuilds, CSR assembly, Dirichlet masks, the checked scipy LU, the
increment update (``docs/benchmarks.md`` section 1 compares the two paths).  Here one nominal
load step (its Newton iterations and step cuts) runs in one compiled call (``step_dense``), or
all of them (``steps_dense``, when ``solve_static`` has no ``on_step`` callback).
``static.solve_static`` takes this path for the problems that ``static.compiled_path_reason``
admits (a ``plain_beam`` problem: HSR elements, point loads, supports, below
``linsolve.SMALL_N`` DOFs, a dense-LU solver).

The arguments are grouped: ``state`` (node_r, node_t, node_q, updated in place), ``mesh``
(node_boundary, node_dof, fixed, sel: the free (r, t) DOFs of the sweeps), ``elements`` (the
``model.elements`` arrays), ``loads`` (``DenseArrays.loads``) and the ``DenseSettings``.

It computes what the Python path computes, in the same order of operations:

* residual ``R(u; lambda) = f_int(u) - lambda f_ext(u)`` (pN, pN um), element residuals from
  ``_hsr_kernels.residual`` added element by element into a dense vector; fixed DOFs zeroed;
* tangent ``K = sum_e K_e - lambda dF_ext/du`` (dense, pN/um, pN, pN um), element blocks from
  ``_hsr_kernels.tangent``, the load stiffness of a dead moment inside an element from
  ``_hsr_kernels.moment_load_tangent``; Dirichlet rows and columns replaced by
  ``max_i |K_ii|`` times the identity (``assembly.apply_dirichlet``);
* ``du = K^{-1} (-R)`` by a banded LU with partial pivoting (``band_factor``: the DOFs of a
  filament are numbered along it, so K has half-bandwidth w = 20, and the LU costs ~n w (2 w)
  instead of n^3 / 3 flops; see ``_use_band``), or by LAPACK gesv (``np.linalg.solve``) when the band is not narrow.  The two differ by ~cond(K) eps
  (1e-9 relative on the EA/EI = 1e8 cantilever), so the Python path (scipy getrf) and this one
  converge to the same state to round-off but may differ by one iteration where round-off decides
  a test at the residual floor; checked as ``linsolve.CheckedSolver``
  does (and retried with gesv once if the check fails): normwise backward error ``||K du + R||_inf / (||K||_inf ||du||_inf + ||R||_inf)`` below
  ``check_tol``; a failed check returns ``LINEAR_FAILED`` and the caller redoes the step on the
  Python path (whose solver falls back to SuperLU);
* update ``r += du_r``, ``t += du_t`` on boundary nodes, ``q <- exp(du_theta) q`` renormalised on
  every node (``model._apply_increment``); then, if ``rt_sweeps`` > 0, the position/tangent
  sweeps of ``StaticProblem.sweep`` (``newton`` module docstring; ``rt_fresh_first``: after the
  first update with the tangent re-evaluated there);
* convergence as ``newton.newton``: ``||R||_2 <= tol_res * scale`` and ``||du||_inf <= tol_inc``
  (um / rad), the round-off stall acceptance ``||du||_inf <= tol_stall * length`` with
  ``||R|| <= stall_factor * tol_res * scale``, divergence ``||R|| > diverge_factor max(R_0, target)``,
  non-finite numbers, ``max_iter``;
* step cutting as ``static.solve_static``: a failed increment is halved (state restored) up to
  ``max_cuts`` times and doubles back after each success, capped at the nominal increment.

Dead point forces enter as precomputed vectors ``H^T F`` (no load stiffness); moments are
re-evaluated at the current triads each time.  The helpers are ``inline="always"`` into
``step_dense``: numba re-optimizes a caller's module together with every compiled callee, so each
extra level of calls would re-optimize the element kernels once more (a longer cold compile).  Norms and the backward-error product are
plain loops, not BLAS.
"""
from typing import NamedTuple

import numpy as np
from numba import njit

from beamfem import _rotations as rot
from beamfem.elements import _hsr_kernels as kern

# status codes of newton_dense / step_dense (index 0 of the info array)
CONVERGED = 0
NONFINITE_RESIDUAL = 1
DIVERGED = 2
MAX_ITER = 3
NONFINITE_INCREMENT = 4  # (reported by the Python path only; here a failed solve check)
LINEAR_FAILED = 5  # backward-error check failed: the caller falls back to the Python path
STEP_FAILED = 6  # step_dense: more than max_cuts cuts



class DenseSettings(NamedTuple):
    """What the compiled Newton reads: the ``newton.NewtonSettings`` tests, the force scale (pN)
    and length (um) of the problem, the solve check's ``check_tol``, the sweeps and the
    half-bandwidth of K (-1: not banded)."""
    tol_res: float
    tol_inc: float
    max_iter: int
    diverge_factor: float
    tol_stall: float
    stall_factor: float
    scale: float
    length: float
    check_tol: float
    sweeps: int
    fresh_first: bool
    band: int

    @classmethod
    def of(cls, settings, scale, length, check_tol, band=-1):
        return cls(float(settings.tol_res), float(settings.tol_inc), int(settings.max_iter),
                   float(settings.diverge_factor), float(settings.tol_stall), float(settings.stall_factor),
                   max(float(scale), 1e-300), float(length), float(check_tol), int(settings.rt_sweeps),
                   bool(settings.rt_fresh_first), int(band))


@njit(cache=True, inline="always")
def residual_dense(state, elements, loads, factor, fixed):
    """R = f_int - factor f_ext (ndof,), zero at fixed DOFs (pN, pN um).

    state: (node_r, node_t, node_q); elements: (nodes, dofs, l, jf, jm, g0, k0, cf, cm) of the HSR
    elements (``model.elements``); loads: (f_dofs (nf, 12), f_vec (nf, 12): DOFs and
    work-conjugate vectors H^T F of the point forces; m_nodes (nm, 3), m_dofs (nm, 9), m_xi (nm,),
    m_mom (nm, 3): the point moments).
    """
    node_r, node_t, node_q = state
    el_nodes, el_dofs, l, jf, jm, g0, k0, cf, cm = elements
    f_dofs, f_vec, m_nodes, m_dofs, m_xi, m_mom = loads
    ndof = fixed.shape[0]
    fi = np.zeros(ndof)
    for e in range(el_nodes.shape[0]):
        x, q1, q2, q3 = kern.gather(node_r, node_t, node_q, el_nodes[e])
        re = kern.residual(x, q1, q2, q3, l[e], jf[e], jm[e], g0[e], k0[e], cf[e], cm[e])
        for i in range(kern.NDOF):
            fi[el_dofs[e, i]] += re[i]
    fe = np.zeros(ndof)
    for k in range(f_dofs.shape[0]):
        for i in range(12):
            fe[f_dofs[k, i]] += factor * f_vec[k, i]
    for k in range(m_dofs.shape[0]):
        mk = factor * m_mom[k]
        nd = m_nodes[k]
        v = kern.moment_load(node_q[nd[0]], node_q[nd[1]], node_q[nd[2]], m_xi[k], mk)
        for i in range(9):
            fe[m_dofs[k, i]] += v[i]
    R = fi - fe
    for i in range(ndof):
        if fixed[i]:
            R[i] = 0.0
    return R


@njit(cache=True, inline="always")
def tangent_dense(state, elements, loads, factor, fixed):
    """Dense K = K_int - factor dF_ext/du with Dirichlet rows/columns -> max|K_ii| I (arguments as
    ``residual_dense``)."""
    node_r, node_t, node_q = state
    el_nodes, el_dofs, l, jf, jm, g0, k0, cf, cm = elements
    m_nodes, m_dofs, m_xi, m_mom = loads[2], loads[3], loads[4], loads[5]
    ndof = fixed.shape[0]
    K = np.zeros((ndof, ndof))
    for e in range(el_nodes.shape[0]):
        x, q1, q2, q3 = kern.gather(node_r, node_t, node_q, el_nodes[e])
        ke = kern.tangent(x, q1, q2, q3, l[e], jf[e], jm[e], g0[e], k0[e], cf[e], cm[e])
        d = el_dofs[e]
        for i in range(kern.NDOF):
            Ki, kei = K[d[i]], ke[i]  # row views (cheaper indexing than K[d[i], d[j]])
            for j in range(kern.NDOF):
                Ki[d[j]] += kei[j]
    for k in range(m_dofs.shape[0]):
        if abs(abs(m_xi[k]) - 1.0) > 1e-14:  # at a node the moment has no load stiffness
            nd = m_nodes[k]
            kl = kern.moment_load_tangent(node_q[nd[0]], node_q[nd[1]], node_q[nd[2]], m_xi[k],
                                          factor * m_mom[k])
            d = m_dofs[k]
            for i in range(9):
                for j in range(9):
                    K[d[i], d[j]] += -kl[i, j]
    scale = 0.0
    for i in range(ndof):
        scale = max(scale, abs(K[i, i]))
    if scale == 0.0:
        scale = 1.0
    for i in range(ndof):
        if fixed[i]:
            K[i, :] = 0.0
            K[:, i] = 0.0
    for i in range(ndof):
        if fixed[i]:
            K[i, i] = scale
    return K


@njit(cache=True)
def apply_increment_dense(state, node_boundary, node_dof, du):
    """r += du_r, t += du_t (boundary nodes); q <- exp(du_theta) q, renormalised (all nodes); state
    (node_r, node_t, node_q) updated in place."""
    node_r, node_t, node_q = state
    th = np.empty(3)
    for n in range(node_q.shape[0]):
        d = node_dof[n]
        if node_boundary[n]:
            for c in range(3):
                node_r[n, c] += du[d + c]
                node_t[n, c] += du[d + 6 + c]
                th[c] = du[d + 3 + c]
        else:
            for c in range(3):
                th[c] = du[d + c]
        q = rot.quat_mul(rot.quat_from_rotvec(th), node_q[n])
        node_q[n] = q / np.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)


@njit(cache=True)
def band_factor(A, w):
    """In-place LU of A (n, n) with nonzeros only in |i - j| <= w, partial pivoting inside the
    band (as LAPACK gbtrf).  Returns (piv, rend, ok): row k was swapped with row piv[k] at step k;
    rend[k]: last column of U's row k that may be nonzero.

    The pivot row's fill can reach column k + 2w, but on a chain of element blocks most rows end
    well before: ``rend`` tracks each row's last possibly nonzero column (swapped with the rows,
    merged into a row when it is eliminated), and the updates run to it only.  Only products with
    exact zeros are skipped, so the factors equal those of the full-band loop bit for bit.
    ok False: a zero pivot (singular; numba would raise).
    """
    n = A.shape[0]
    piv = np.empty(n, np.int64)
    rend = np.empty(n, np.int64)
    for i in range(n):
        j = min(n - 1, i + w)
        while j > i and A[i, j] == 0.0:
            j -= 1
        rend[i] = j
    for k in range(n):
        iend = min(n - 1, k + w)
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, iend + 1):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                p = i
        piv[k] = p
        if p != k:
            je = max(rend[k], rend[p])
            ak, ap = A[k], A[p]
            for j in range(k, je + 1):
                t = ak[j]
                ak[j] = ap[j]
                ap[j] = t
            t2 = rend[k]
            rend[k] = rend[p]
            rend[p] = t2
        pk = A[k, k]
        if pk == 0.0:
            return piv, rend, False
        jend = rend[k]
        m = jend - k
        ak = A[k, k + 1:jend + 1]  # 1D views: numba vectorizes these loops (docs/benchmarks.md, section 1)
        for i in range(k + 1, iend + 1):
            if A[i, k] != 0.0:
                f = A[i, k] / pk
                A[i, k] = f
                ai = A[i, k + 1:jend + 1]
                for j in range(m):
                    ai[j] -= f * ak[j]
                if jend > rend[i]:
                    rend[i] = jend
    return piv, rend, True


@njit(cache=True)
def band_lu_solve(A, piv, rend, b, w):
    """x = K^{-1} b from ``band_factor``'s (A, piv, rend) (multipliers in A's strict lower band)."""
    n = A.shape[0]
    x = b.copy()
    for k in range(n):
        p = piv[k]
        if p != k:
            t = x[k]
            x[k] = x[p]
            x[p] = t
        xk = x[k]
        if xk != 0.0:
            for i in range(k + 1, min(n - 1, k + w) + 1):
                x[i] -= A[i, k] * xk
    for k in range(n - 1, -1, -1):
        s = x[k]
        for j in range(k + 1, rend[k] + 1):
            s -= A[k, j] * x[j]
        x[k] = s / A[k, k]
    return x


@njit(cache=True)
def band_solve(K, b, w):
    """x = K^{-1} b for K (n, n) with nonzeros only in |i - j| <= w (``band_factor``); a zero pivot
    gives NaNs (the caller's check rejects them)."""
    A = K.copy()
    piv, rend, ok = band_factor(A, w)
    if not ok:
        return np.full(K.shape[0], np.nan)
    return band_lu_solve(A, piv, rend, b, w)


@njit(cache=True)
def _use_band(n, w):
    """Banded LU rather than LAPACK gesv for K (n, n) of half-bandwidth w (w < 0: not banded):
    for w <= 24 (one HSR filament's DOFs span w = 20) or 5 w <= n: the banded elimination does
    O(n w^2) work against gesv's O(n^3), and gesv's blocked kernels win on dense bands from
    w ~ n / 5 (CPU times: docs/benchmarks.md, section 1)."""
    return 0 <= w and (w <= 24 or 5 * w <= n)


@njit(cache=True)
def _solve(K, b, w):
    """``band_solve`` where ``_use_band``, else LAPACK gesv."""
    if _use_band(K.shape[0], w):
        return band_solve(K, b, w)
    return np.linalg.solve(K, b)


@njit(cache=True)
def _norm2(v):
    """||v||_2 by a plain loop: numba's np.dot goes to BLAS, whose worker threads then spin and
    bill CPU time to this process on a loaded machine."""
    s = 0.0
    for i in range(v.shape[0]):
        s += v[i] * v[i]
    return np.sqrt(s)


@njit(cache=True)
def _backward_error(K, x, b, w):
    """||K x - b||_inf / (||K||_inf ||x||_inf + ||b||_inf), as ``linsolve.CheckedSolver``; loops
    over the band |i - j| <= w only (w < 0: all of K), no BLAS (see ``_norm2``)."""
    n = K.shape[0]
    normK, res = 0.0, 0.0
    for i in range(n):
        j0, j1 = (max(0, i - w), min(n, i + w + 1)) if w >= 0 else (0, n)
        row, kx = 0.0, 0.0
        for j in range(j0, j1):
            row += abs(K[i, j])
            kx += K[i, j] * x[j]
        normK = max(normK, row)
        res = max(res, abs(kx - b[i]))
    den = normK * np.abs(x).max() + np.abs(b).max()
    return res / den if den > 0 else res


@njit(cache=True)
def _checked_solve(K, R, check_tol, w):
    """du = K^{-1} (-R) and whether its normwise backward error is <= check_tol (band LU first,
    then LAPACK gesv if the band result fails the check)."""
    b = -R
    du = _solve(K, b, w)
    rel = _backward_error(K, du, b, w)
    if not (np.isfinite(rel) and rel <= check_tol) and _use_band(K.shape[0], w):
        du = np.linalg.solve(K, b)
        rel = _backward_error(K, du, b, w)
    return du, np.isfinite(rel) and rel <= check_tol


@njit(cache=True, inline="always")
def sweeps_dense(state, mesh, elements, loads, factor, K, R, du, n, w):
    """Position/tangent sweeps after a Newton update, as ``StaticProblem.sweep``.

    For fixed triads the force residual is linear in (r, t), so ``K_ss d = -R_s`` with the (r, t)
    block of the iteration's tangent (s = free r, t DOFs ``sel``) removes the stretch that the
    linearized position update leaves after a finite rotation (~EA dtheta^2 / 2).  A sweep is kept
    only if ||R|| drops; they stop when it drops by less than half.  w: half-bandwidth of K (the
    block of sorted DOFs keeps it); mesh: (node_boundary, node_dof, fixed, sel).  Returns
    (R, du + sum d).
    """
    node_r, node_t, node_q = state
    node_boundary, node_dof, fixed, sel = mesh
    ns = sel.shape[0]
    total = du.copy()
    if ns == 0:
        return R, total
    Kss = np.empty((ns, ns))
    for i in range(ns):
        for j in range(ns):
            Kss[i, j] = K[sel[i], sel[j]]
    # K_ss is factored once per call (not once per sweep): the sweeps differ in the right side only
    use_band = _use_band(ns, w)
    piv, rend = np.empty(0, np.int64), np.empty(0, np.int64)
    if use_band:
        piv, rend, ok = band_factor(Kss, w)
        if not ok:
            return R, total
    rn = _norm2(R)
    step = np.zeros(du.shape[0])
    b = np.empty(ns)
    sr, st, sq = np.empty_like(node_r), np.empty_like(node_t), np.empty_like(node_q)
    for _ in range(n):
        for i in range(ns):
            b[i] = -R[sel[i]]
        if use_band:
            d = band_lu_solve(Kss, piv, rend, b, w)
        else:
            d = np.linalg.solve(Kss, b)
        if not np.all(np.isfinite(d)):
            break
        sr[:] = node_r
        st[:] = node_t
        sq[:] = node_q
        for i in range(ns):
            step[sel[i]] = d[i]
        apply_increment_dense(state, node_boundary, node_dof, step)
        R2 = residual_dense(state, elements, loads, factor, fixed)
        n2 = _norm2(R2)
        if not n2 < rn:  # no gain (or non-finite): keep the Newton iterate
            node_r[:] = sr
            node_t[:] = st
            node_q[:] = sq
            break
        for i in range(ns):
            total[sel[i]] += d[i]
        stop = n2 > 0.5 * rn
        R, rn = R2, n2
        if stop:
            break
    return R, total


@njit(cache=True, inline="always")
def newton_dense(state, mesh, elements, loads, factor, cfg):
    """Newton at load factor ``factor`` from the current state (updated in place).

    Returns (status, iterations, last ||R||, target, last ||du||_inf); the same tests, in the
    same order, as ``newton.newton``; mesh: (node_boundary, node_dof, fixed, sel), sel the free
    (r, t) DOFs of the sweeps; cfg: ``DenseSettings``.
    """
    node_boundary, node_dof, fixed = mesh[0], mesh[1], mesh[2]
    target = cfg.tol_res * cfg.scale
    R = residual_dense(state, elements, loads, factor, fixed)
    inc = np.inf
    r0 = -1.0  # unset
    it = 0
    rn = 0.0
    for it in range(cfg.max_iter + 1):
        rn = _norm2(R)
        if not np.isfinite(rn):
            return NONFINITE_RESIDUAL, it, rn, target, inc
        if rn <= target and (it == 0 or inc <= cfg.tol_inc):
            break
        if inc <= cfg.tol_stall * cfg.length and rn <= cfg.stall_factor * target:
            break  # increment at round-off level: no further iteration can move the state
        if r0 < 0.0:
            r0 = rn
        if rn > cfg.diverge_factor * max(r0, target):
            return DIVERGED, it, rn, target, inc
        if it == cfg.max_iter:
            return MAX_ITER, it, rn, target, inc
        K = tangent_dense(state, elements, loads, factor, fixed)
        du, ok = _checked_solve(K, R, cfg.check_tol, cfg.band)
        if not ok:  # includes a non-finite du (the Python path's solver would fall back)
            return LINEAR_FAILED, it, rn, target, inc
        apply_increment_dense(state, node_boundary, node_dof, du)
        R = residual_dense(state, elements, loads, factor, fixed)
        if cfg.sweeps > 0:
            Ks = K
            if cfg.fresh_first and it == 0:  # the predictor: sweep with the exact (r, t) block
                Ks = tangent_dense(state, elements, loads, factor, fixed)
            R, du = sweeps_dense(state, mesh, elements, loads, factor, Ks, R, du, cfg.sweeps, cfg.band)
        inc = np.abs(du).max()
    return CONVERGED, it, rn, target, inc


@njit(cache=True)
def step_dense(state, mesh, elements, loads, cfg, lam, target, nominal, max_cuts):
    """One nominal load step: lambda from ``lam`` to ``target`` with halving on failure.

    Returns info (11,) = [status, lambda reached, iterations, substeps, cuts, last failed trial
    factor, its Newton status, last ||R||, tolerance, last ||du||, iteration]; status CONVERGED, STEP_FAILED
    (state restored to the last converged sub-step) or LINEAR_FAILED (state restored, lambda at
    the last converged sub-step: redo the rest on the Python path).
    """
    node_r, node_t, node_q = state
    info = np.zeros(11)
    dlam = nominal
    iters, sub, cuts = 0, 0, 0
    sr, st, sq = node_r.copy(), node_t.copy(), node_q.copy()
    while lam < target - 1e-14:
        trial = min(lam + dlam, target)
        sr[:] = node_r
        st[:] = node_t
        sq[:] = node_q
        status, it, rn, tol, inc = newton_dense(state, mesh, elements, loads, trial, cfg)
        if status != CONVERGED:
            node_r[:] = sr
            node_t[:] = st
            node_q[:] = sq
            info[5], info[6], info[7], info[8], info[9], info[10] = trial, status, rn, tol, inc, it
            if status == LINEAR_FAILED:
                info[0], info[1], info[2], info[3], info[4] = LINEAR_FAILED, lam, iters, sub, cuts
                return info
            cuts += 1
            if cuts > max_cuts:
                info[0], info[1], info[2], info[3], info[4] = STEP_FAILED, lam, iters, sub, cuts
                return info
            dlam *= 0.5
            continue
        iters += it
        lam = trial
        sub += 1
        dlam = min(2.0 * dlam, nominal)
    info[0], info[1], info[2], info[3], info[4] = CONVERGED, lam, iters, sub, cuts
    return info


@njit(cache=True)
def steps_dense(state, mesh, elements, loads, cfg, steps, max_cuts):
    """All nominal load steps k = 1 ... steps (targets k / steps, the last 1.0) in one call, as
    ``static.solve_static`` runs them one ``step_dense`` call at a time (no Python and dispatch
    between the steps).  Returns info (steps, 11): row k - 1 is ``step_dense``'s info of step
    k; rows after the first non-converged step stay zero (status 0 with lambda 0: not run)."""
    out = np.zeros((steps, 11))
    nominal = 1.0 / steps
    lam = 0.0
    for k in range(1, steps + 1):
        target = k * nominal if k < steps else 1.0
        info = step_dense(state, mesh, elements, loads, cfg, lam, target, nominal, max_cuts)
        out[k - 1] = info
        if info[0] != CONVERGED:
            break
        lam = info[1]
    return out


# ------------------------------------------------------------------ Python side: packing, messages

def sweep_dofs(node_dof, node_boundary, fixed):
    """``StaticProblem.sweep_dofs`` for the DOF layout of ``apply_increment_dense`` (boundary
    node: r, theta, t at node_dof + 0..2, 3..5, 6..8): free r and t DOFs, sorted (int64)."""
    d = node_dof[node_boundary][:, None] + np.array([0, 1, 2, 6, 7, 8])
    d = d.ravel()
    return np.ascontiguousarray(np.sort(d[~fixed[d]]), np.int64)


class DenseArrays:
    """The arrays ``step_dense`` needs, built once per problem (views of the model's state)."""

    def __init__(self, problem, check_tol):
        from beamfem.loads import _position_dofs, _rotation_dofs, shape_matrix
        m = problem.model
        el = m.elements
        f_dofs, f_vec, m_nodes, m_dofs, m_xi, m_mom = [], [], [], [], [], []
        for ld in problem.loads:
            if np.any(ld.force):
                f_dofs.append(_position_dofs(m, ld.element))
                f_vec.append(shape_matrix(m, ld.element, ld.xi).T @ ld.force)
            if np.any(ld.moment):
                m_nodes.append(el.nodes[ld.element])
                m_dofs.append(_rotation_dofs(m, ld.element))
                m_xi.append(ld.xi)
                m_mom.append(np.asarray(ld.moment, float))
        i64 = np.int64
        self.loads = (np.array(f_dofs, i64).reshape(-1, 12), np.array(f_vec, float).reshape(-1, 12),
                      np.array(m_nodes, i64).reshape(-1, 3), np.array(m_dofs, i64).reshape(-1, 9),
                      np.array(m_xi, float).reshape(-1), np.array(m_mom, float).reshape(-1, 3))
        self.elements = (el.nodes, el.dofs, el.l, el.jf, el.jm, el.g0, el.k0, el.cf, el.cm)
        fixed = np.ascontiguousarray(problem.fixed, bool)
        self.sel = sweep_dofs(m.node_dof, m.node_boundary, fixed)
        self.mesh = (np.ascontiguousarray(m.node_boundary, bool), np.ascontiguousarray(m.node_dof, i64),
                     fixed, self.sel)
        # half-bandwidth: an element (and a moment load inside it) couples its own DOFs only
        band = int((el.dofs.max(axis=1) - el.dofs.min(axis=1)).max()) if len(el.dofs) else 0
        self.settings = DenseSettings.of(problem.settings, problem.scale, problem.length, check_tol, band)

    def steps(self, model, steps, max_cuts):
        """``steps_dense`` on the model's state arrays (updated in place); returns its info rows."""
        return steps_dense((model.node_r, model.node_t, model.node_q), self.mesh, self.elements, self.loads,
                           self.settings, int(steps), int(max_cuts))

    def step(self, model, lam, target, nominal, max_cuts):
        """``step_dense`` on the model's state arrays (updated in place); returns its info."""
        return step_dense((model.node_r, model.node_t, model.node_q), self.mesh, self.elements, self.loads,
                          self.settings, float(lam), float(target), float(nominal), int(max_cuts))


def failure_message(info, max_iter):
    """The ``NewtonFailure`` text ``newton.newton`` would give for a failed Newton status."""
    status, rn, tol, inc, it = int(info[6]), info[7], info[8], info[9], int(info[10])
    if status == NONFINITE_RESIDUAL:
        return f"non-finite residual at iteration {it}"
    if status == DIVERGED:
        return f"residual diverged to {rn:.3g} at iteration {it}"
    return (f"no convergence in {max_iter} iterations (residual {rn:.3e}, tolerance {tol:.3e}, "
            f"last increment {inc:.3e})")

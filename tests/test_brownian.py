"""Verification of the Brownian dynamics layer (issue 3, "Verification" bullets 1-3; docs/model.md
section 3 and section 6 items 5-8).

All runs use the paper's F-actin section (E = 1e9 pN/um^2, A = 1.9e-7 um^2, I = 2.85e-11 um^4,
l_p = EI/kT = 7.05 um), eta = 1e-3 Pa s, kT = 4.0453e-3 pN um (293 K), the drag radius
r = (4 I/pi)^(1/4) and the default spin factor.  Several identical filaments far apart in one
``BeamModel`` are independent replicas (no interaction terms), which spreads the per-iteration
overhead; every statistical tolerance below is a stated multiple (4 unless said) of a standard
error computed *a priori* from the sample size, and the comments give the size of error each
test can see.  Fixed seeds throughout.  CPU time of the file: ~40-50 s (SuperLU, numba kernels
cached; ~16 s of it the tangent-correlation test).  Bullet 4 of the issue (free linkers) belongs
to the linker tests; the stepping tests cover the time integrator (retry with the same noise,
restore rule, StepError).
"""
import numpy as np
import pytest
from scipy.linalg import eigh
from scipy.optimize import brentq

from beamfem.brownian import SPIN_FACTOR_DEFAULT, DragCoefficients, ThermalNoise, ViscousDrag, position_dofmap
from beamfem.dynamics import BrownianProblem, StepError, StepSettings
from beamfem.linsolve import SuperLUSolver
from beamfem.model import BeamModel, Stiffness
from beamfem.newton import NewtonFailure, NewtonSettings
from beamfem.post import point_values

KT = 4.0453e-3          # pN um at 293 K
ETA = 1e-3              # pN s/um^2
I_ACTIN = 2.85e-11      # um^4
EI = 1e9 * I_ACTIN      # pN um^2
LP = EI / KT            # 7.045 um
RADIUS = (4 * I_ACTIN / np.pi) ** 0.25


def stiffness(bending_factor=1.0):
    return Stiffness.from_material(E=1e9, G=1e9 / 2.6, A=1.9e-7, I2=I_ACTIN * bending_factor,
                                   I3=I_ACTIN * bending_factor, Ip=5.7e-11)


def make_problem(n_rep, n_el, length, bending_factor=1.0, settings=None):
    """n_rep straight filaments along x, 10 um apart; returns (model, coefficients, noise, problem)."""
    polys = [np.array([[0.0, 10.0 * k, 0.0], [length, 10.0 * k, 0.0]]) for k in range(n_rep)]
    m = BeamModel.from_polylines(polys, n_el, stiffness(bending_factor))
    c = DragCoefficients.cylinder(ETA, RADIUS, spin_factor=SPIN_FACTOR_DEFAULT)
    drag, noise = ViscousDrag(m, c), ThermalNoise(m, c, KT)
    return m, c, noise, BrownianProblem(m, drag, noise, solver=SuperLUSolver(), settings=settings)


def assemble(ndof, dofmap, blocks):
    """Dense global matrix from element blocks (ne, nd, nd) on dofmap (ne, nd)."""
    out = np.zeros((ndof, ndof))
    for d, b in zip(dofmap, blocks):
        out[np.ix_(d, d)] += b
    return out


def scatter(ndof, dofmap, vals):
    out = np.zeros(ndof)
    np.add.at(out, dofmap.ravel(), vals.ravel())
    return out


# --- centreline post-processing, written independently of beamfem's kernels ------------------------

def _hermite(xi, h):
    """Cubic Hermite values and d/dxi on [-1, 1] for [r1, t1, r2, t2] (tangent columns times h = l/2)."""
    n = np.stack([(2 - 3 * xi + xi ** 3) / 4, h * (1 - xi - xi ** 2 + xi ** 3) / 4,
                  (2 + 3 * xi - xi ** 3) / 4, h * (-1 - xi + xi ** 2 + xi ** 3) / 4], -1)
    d = np.stack([(-3 + 3 * xi ** 2) / 4, h * (-1 - 2 * xi + 3 * xi ** 2) / 4,
                  (3 - 3 * xi ** 2) / 4, h * (-1 + 2 * xi + 3 * xi ** 2) / 4], -1)
    return n, d


def centreline(m, npts=6):
    """Positions and unit tangents (n_fil, n_el * npts, 3) at Gauss points of every element, their
    reference arc length s and weights ds (straight, equal elements)."""
    xg, wg = np.polynomial.legendre.leggauss(npts)
    nodes = np.array([m.elements.nodes[f.elements] for f in m.filaments])      # (nf, ne, 3)
    x = np.stack([m.node_r[nodes[..., 0]], m.node_t[nodes[..., 0]],
                  m.node_r[nodes[..., 1]], m.node_t[nodes[..., 1]]], -2)       # (nf, ne, 4, 3)
    h = 0.5 * m.elements.l[0]
    n, d = _hermite(xg, h)
    r = np.einsum("ga,feaj->fegj", n, x)
    rp = np.einsum("ga,feaj->fegj", d, x)
    t = rp / np.linalg.norm(rp, axis=-1, keepdims=True)
    nf, ne = x.shape[:2]
    s = (np.arange(ne)[:, None] * 2 * h + h * (xg + 1)).ravel()
    return r.reshape(nf, -1, 3), t.reshape(nf, -1, 3), s, np.tile(h * wg, ne)


def end_to_end(m):
    """End-to-end vectors (n_fil, 3)."""
    first = [m.elements.nodes[f.elements[0], 0] for f in m.filaments]
    last = [m.elements.nodes[f.elements[-1], 1] for f in m.filaments]
    return m.node_r[last] - m.node_r[first]


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def perp_frame(u, ref=None):
    """Two unit vectors perpendicular to each row of u (from the lab axis least parallel to u, or ref)."""
    a = np.eye(3)[np.argmin(np.abs(u), axis=1)] if ref is None else np.broadcast_to(ref, u.shape)
    e2 = unit(np.cross(a, u))
    return e2, np.cross(u, e2)


# --- 1. discrete fluctuation-dissipation (docs/model.md section 6 item 5) ------------------------------

def bent_state(m, rng):
    """A deformed, stretched, non-planar state: helix-like arc, |t| != 1, random perturbations."""
    b = m.node_boundary
    s = np.linspace(0.0, m.filaments[0].length, b.size)[b]
    a = s / 2.0
    m.node_r[b] = 1.01 * np.c_[2.0 * np.sin(a), 2.0 * (1 - np.cos(a)), 0.3 * s] + 0.02 * rng.standard_normal((b.sum(), 3))
    m.node_t[b] = 1.01 * np.c_[np.cos(a), np.sin(a), np.full(b.sum(), 0.3)] + 0.05 * rng.standard_normal((b.sum(), 3))


def whitened_chi2(F, Sigma):
    """T = N sum_{i<j} S_ij^2 + (N/2) sum_i (S_ii - 1)^2 of the whitened sample second moment
    S = (1/N) sum w w^T, w = chol(Sigma)^-1 F (zero mean known).  For F ~ N(0, Sigma) each
    off-diagonal N S_ij^2 and each (N/2)(S_ii - 1)^2 is asymptotically chi^2_1 and they are
    independent, so T ~ chi^2 with p(p+1)/2 dof (Wishart, N -> infinity)."""
    N = len(F)
    w = np.linalg.solve(np.linalg.cholesky(Sigma), F.T).T
    S = w.T @ w / N
    return N * np.sum(np.triu(S, 1) ** 2) + 0.5 * N * np.sum((np.diag(S) - 1.0) ** 2)


def test_fluctuation_dissipation_on_a_bent_filament():
    rng = np.random.default_rng(11)
    m, c, noise, p = make_problem(1, 4, 4.0)
    straight = assemble(m.ndof, noise.dofmap, p.drag.damping_matrix_blocks())
    bent_state(m, rng)
    dt = 0.01
    C = assemble(m.ndof, noise.dofmap, p.drag.damping_matrix_blocks())

    # C_h is the matrix the dynamics actually uses: the drag force of any velocity v is C_h v and
    # the drag tangent at zero velocity is C_h/dt (position/tangent DOFs; deterministic, to round-off)
    v = rng.standard_normal(m.ndof)
    v[~np.isin(np.arange(m.ndof), noise.dofmap)] = 0.0
    now = m.state()
    m.apply_increment(-v * dt)
    previous = m.state()
    m.set_state(now)
    (ft, _), (kt, _) = p.drag.evaluate(previous, dt, tangent=True)
    np.testing.assert_allclose(scatter(m.ndof, p.drag.dofmaps[0], ft), C @ v, rtol=1e-10, atol=1e-14)
    (_, _), (k0, _) = p.drag.evaluate(now, dt, tangent=True)
    np.testing.assert_allclose(assemble(m.ndof, p.drag.dofmaps[0], k0), C / dt, rtol=1e-12, atol=1e-16)

    idx = np.unique(noise.dofmap)              # the 30 position and tangent DOFs
    Sigma = (2 * KT / dt) * C[np.ix_(idx, idx)]
    N = 40000
    F = np.array([scatter(m.ndof, noise.dofmap, noise.element_forces(noise.draw(rng), dt))[idx]
                  for _ in range(N)])
    # per-entry bound: Var(S_ij) = (Sigma_ii Sigma_jj + Sigma_ij^2)/N for the zero-mean second
    # moment; 465 entries, Bonferroni at 5 standard errors: P(false alarm) < 465 * 5.7e-7 = 3e-4
    S = F.T @ F / N
    z = (S - Sigma) / np.sqrt((np.outer(np.diag(Sigma), np.diag(Sigma)) + Sigma ** 2) / N)
    assert np.abs(z[np.triu_indices(len(idx))]).max() < 5.0
    # chi-square test of the whole matrix: dof k = 465, mean k, sd sqrt(2k) = 30.5; accept below
    # k + 5 sd.  Power: a 2 % error in the noise amplitude adds about 2 N p (0.02)^2 = 960.
    k = len(idx) * (len(idx) + 1) / 2
    limit = k + 5 * np.sqrt(2 * k)
    assert whitened_chi2(F, Sigma) < limit
    # ... and the same samples reject a 2 % wrong amplitude and the damping matrix of the straight
    # (undeformed) state, so the test sees the configuration dependence of the noise
    assert whitened_chi2(F, 1.02 ** 2 * Sigma) > limit
    assert whitened_chi2(F, (2 * KT / dt) * straight[np.ix_(idx, idx)]) > limit


# --- 4. Newton / adaptive stepping -----------------------------------------------------------------

class ScriptedStep:
    """Wraps ``problem.step``: records every attempted sub-step; ``fail(h, call)`` decides whether to
    make it fail (after scrambling the state, as a diverging Newton would leave it)."""

    def __init__(self, problem, fail):
        self.p, self.orig, self.fail, self.calls = problem, problem.step, fail, []
        self.rng = np.random.default_rng(5)

    def __call__(self, h):
        call = len(self.calls)
        self.calls.append(h)
        if self.fail(h, call):
            self.p.model.apply_increment(0.05 * self.rng.standard_normal(self.p.model.ndof))
            raise NewtonFailure("scripted failure")
        return self.orig(h)


def flexible_pair(settings=None):
    """Two identical problems (flexible 4 um filament, 4 elements) and one noise sample."""
    a = make_problem(1, 4, 4.0, settings=settings)
    b = make_problem(1, 4, 4.0, settings=settings)
    normals = a[2].draw(np.random.default_rng(21))
    return a, b, normals


def states_equal(m1, m2, atol=1e-12):
    return all(np.allclose(x, y, rtol=0, atol=atol, equal_nan=True) for x, y in zip(m1.state(), m2.state()))


def test_failed_step_is_retried_with_the_same_noise():
    dt = 0.01
    (m, _, _, p), (m2, _, _, p2), normals = flexible_pair()
    p.step = ScriptedStep(p, lambda h, call: call == 0)
    info = p.advance(dt, normals)
    assert p.step.calls == [dt, dt / 2, dt / 2]
    assert info["substeps"] == 2 and info["min_dt"] == dt / 2
    # the same result by hand: the base step's thermal force (std sqrt(2kT/dt), drawn from the state
    # at the start of the base step) held over two explicit half steps
    p2.set_noise(normals, dt)
    p2.step(dt / 2)
    p2.step(dt / 2)
    assert states_equal(m, m2)
    # and it is not what a single full step gives (the comparison can fail)
    (m3, _, _, p3), _, _ = flexible_pair()
    p3.advance(dt, normals)
    assert not states_equal(m, m3, atol=1e-6)


def test_natural_newton_failures_replay_with_the_same_noise():
    """Real Newton failures (max_iter too small for the full step): the converged sub-steps replayed
    by hand with the base step's noise give the same state."""
    dt = 0.01
    settings = StepSettings(newton=NewtonSettings(tol_res=1e-8, tol_inc=1e-9, max_iter=5))
    (m, _, _, p), (m2, _, _, p2), normals = flexible_pair(settings)
    log = []
    orig = p.step

    def logged(h):
        try:
            it = orig(h)
        except NewtonFailure:
            log.append((h, False))
            raise
        log.append((h, True))
        return it

    p.step = logged
    info = p.advance(dt, normals)
    assert any(not ok for _, ok in log), "max_iter=5 should make the full step fail"
    assert info["substeps"] == sum(ok for _, ok in log) > 1
    p2.set_noise(normals, dt)
    for h, ok in log:
        if ok:
            p2.step(h)
    assert states_equal(m, m2)


def test_restore_rule_after_halving():
    """Documented rule: after restore_after = 4 converged sub-steps at a level, the sub-step doubles
    when that stays aligned with the base step."""
    dt = 0.01
    (m, _, _, p), _, normals = flexible_pair()
    p.step = ScriptedStep(p, lambda h, call: call < 3)       # dt, dt/2, dt/4 fail
    info = p.advance(dt, normals)
    assert np.allclose(p.step.calls, [dt, dt / 2, dt / 4] + [dt / 8] * 4 + [dt / 4] * 2)
    assert info["substeps"] == 6 and np.isclose(info["min_dt"], dt / 8)


def test_step_error_when_halvings_are_exhausted():
    dt = 0.01
    settings = StepSettings(max_halvings=3)
    (m, _, _, p), _, normals = flexible_pair(settings)
    start = m.state()
    p.step = ScriptedStep(p, lambda h, call: True)
    with pytest.raises(StepError, match=r"t = 1\.25 s.*3 halvings"):
        p.advance(dt, normals, time=1.25)
    assert np.allclose(p.step.calls, [dt / 2 ** k for k in range(4)])
    assert all(np.array_equal(x, y, equal_nan=True) for x, y in zip(m.state(), start))     # state restored
    # a genuine failure: one Newton iteration can never meet the increment test
    settings = StepSettings(max_halvings=2, newton=NewtonSettings(max_iter=1))
    (m, _, _, p), _, normals = flexible_pair(settings)
    with pytest.raises(StepError, match="did not converge"):
        p.advance(dt, normals)


# --- 2. stiff free filament: translational and rotational diffusion (docs/model.md section 6 item 6) --------

def test_stiff_filament_diffusion():
    """EI x 1e4 (l_p = 7e4 um), L = 4 um, 4 elements, same drag; 16 rods x 400 steps of 0.01 s.

    A free rigid rod is a Markov process whose increment over a step, seen in the body frame at
    the start of that step, does not depend on the past: each (rod, step) is an independent short
    run.  Centre of mass from the Hermite centreline (6-point Gauss per element); axis u = unit
    end-to-end vector.  Bending is irrelevant: its slowest mode relaxes in ~2e-5 s << dt, its
    variance is tiny (L/l_p ~ 6e-5) and implicit Euler samples only 2/(2 + k dt) ~ 5e-3 of it.
    Predictions: <dx_par^2> = 2 D_par t and per perpendicular direction 2 D_perp t,
    <1 - u(t).u(0)> = 1 - exp(-2 D_r t).  Resolution (4 SE at t = dt): 7 % on D_par, 5 % on D_perp
    and D_r, so e.g. swapped gamma_par/gamma_perp (x2) or a noise amplitude off by 4 % is seen.
    """
    n_rep, n_steps, dt, L = 16, 400, 0.01, 4.0
    m, c, noise, p = make_problem(n_rep, 4, L, bending_factor=1e4)
    D_par = KT / (c.gamma_par * L)                   # 0.161 um^2/s
    D_perp = KT / (c.gamma_perp * L)                 # 0.0805 um^2/s
    D_r = 12 * KT / (c.gamma_perp * L ** 3)          # 0.0604 1/s
    np.testing.assert_allclose([D_par, D_perp, D_r], [0.161, 0.0805, 0.0604], rtol=3e-3)   # docs/model.md
    rng = np.random.default_rng(7)

    def com():
        r, _, _, w = centreline(m)
        return np.einsum("fpj,p->fj", r, w) / L

    X, U = [com()], [unit(end_to_end(m))]
    for _ in range(n_steps):
        p.advance(dt, noise.draw(rng))
        X.append(com())
        U.append(unit(end_to_end(m)))
    X, U = np.array(X), np.array(U)

    for window in (1, 10):                           # t = 0.01 s and 0.1 s (non-overlapping windows)
        t = window * dt
        x0, x1 = X[:-1:window].reshape(-1, 3), X[window::window].reshape(-1, 3)
        u0, u1 = U[:-1:window].reshape(-1, 3), U[window::window].reshape(-1, 3)
        d = x1 - x0
        e2, e3 = perp_frame(u0)
        par = np.einsum("ij,ij->i", d, u0)
        perp = np.r_[np.einsum("ij,ij->i", d, e2), np.einsum("ij,ij->i", d, e3)]
        N = len(par)                                 # 6400 (window 1), 640 (window 10)
        # mean of squares of N zero-mean Gaussians: relative standard error sqrt(2/N); 2N for perp
        ratio_par = np.mean(par ** 2) / (2 * D_par * t)
        ratio_perp = np.mean(perp ** 2) / (2 * D_perp * t)
        assert abs(ratio_par - 1) < 4 * np.sqrt(2 / N), (window, ratio_par)
        assert abs(ratio_perp - 1) < 4 * np.sqrt(1 / N), (window, ratio_perp)
        # 1 - u.u0 ~ |du|^2/2 with du a 2D isotropic Gaussian: exponential, relative error 1/sqrt(N)
        ratio_rot = np.mean(1 - np.einsum("ij,ij->i", u1, u0)) / (1 - np.exp(-2 * D_r * t))
        assert abs(ratio_rot - 1) < 4 / np.sqrt(N), (window, ratio_rot)
        print(f"t = {t:g} s, N = {N}: D_par {ratio_par:.4f}, D_perp {ratio_perp:.4f}, D_r {ratio_rot:.4f} "
              f"(x predicted; 4 SE = {4 * np.sqrt(2 / N):.3f}, {4 * np.sqrt(1 / N):.3f}, {4 / np.sqrt(N):.3f})")


# --- 3. flexible free filament: bending-mode amplitudes (docs/model.md section 6 item 8) ---------------

def cosine_modes(m, nmax):
    """Gittes' amplitudes a_n = sqrt(2/L) int theta(s) cos(n pi s/L) ds (n_fil, 2 planes, nmax) of the
    tangent angles projected on the two planes through the end-to-end axis."""
    r, t, s, w = centreline(m)
    L = m.filaments[0].length
    u = unit(end_to_end(m))
    e2, e3 = perp_frame(u)
    tu = np.einsum("fpj,fj->fp", t, u)
    basis = np.sqrt(2 / L) * np.cos(np.pi * np.arange(1, nmax + 1)[:, None] * s[None, :] / L) * w
    return np.stack([np.arctan2(np.einsum("fpj,fj->fp", t, e), tu) @ basis.T for e in (e2, e3)], 1)


def free_free_modes(L, n_modes=60):
    """Wavenumbers beta_m (cos(beta L) cosh(beta L) = 1) and slopes Y_m'(s) of the L2-normalised
    bending eigenfunctions of a free-free beam, on a 400-point Gauss grid (s, ds).  The hyperbolic
    parts are written with decaying exponentials so that no cancellation of e^(beta L) occurs."""
    xg, wg = np.polynomial.legendre.leggauss(400)
    s, ds = L * (xg + 1) / 2, L * wg / 2
    out = []
    for k in range(1, n_modes + 1):
        g = (k + 0.5) * np.pi                   # asymptote; exact to 1e-7 from k = 7 on
        bl = brentq(lambda x: np.cos(x) * np.cosh(x) - 1.0, g - 0.3, g + 0.3) if k <= 6 else g
        b = bl / L
        den = 0.5 * (1 - np.exp(-2 * bl)) - np.sin(bl) * np.exp(-bl)       # (sinh - sin) e^-bL
        sig = (0.5 * (1 + np.exp(-2 * bl)) - np.cos(bl) * np.exp(-bl)) / den
        one_minus = (np.cos(bl) - np.sin(bl) - np.exp(-bl)) * np.exp(-bl) / den
        ep, em = np.exp(b * s - bl), np.exp(-b * s)                          # e^(bs) scaled by e^-bL
        # cosh(bs) - sig sinh(bs) = ((1 - sig) e^bs + (1 + sig) e^-bs)/2, e^bs (1 - sig) = ep * one_minus e^bL
        Y = 0.5 * (one_minus * np.exp(bl) * ep + (1 + sig) * em) + np.cos(b * s) - sig * np.sin(b * s)
        Yp = b * (0.5 * (one_minus * np.exp(bl) * ep - (1 + sig) * em) - np.sin(b * s) - sig * np.cos(b * s))
        out.append((b, Yp / np.sqrt(np.sum(ds * Y ** 2))))
    return out, s, ds


def gittes_amplitudes(L, nmax, dt, gamma_perp):
    """<a_n^2> in equilibrium and as sampled by implicit Euler with step dt (small deflections).

    The cosine modes are not the relaxation modes: a_n = sum_m c_nm b_m over the free-free
    eigenmodes b_m (variance kT/(EI beta_m^4), OU rate k_m = EI beta_m^4/gamma_perp), with
    c_nm = sqrt(2/L) int Y_m' cos(q_n s) ds.  Implicit Euler samples an OU mode's variance times
    2/(2 + k dt) (stationary variance of x' = (x + noise)/(1 + k dt)), so
    <a_n^2>_dt = sum_m c_nm^2 kT/(EI beta_m^4) 2/(2 + k_m dt).  With dt -> 0 the sum reproduces
    1/(l_p q_n^2) to 1e-5 (60 modes), which the test checks.
    """
    modes, s, ds = free_free_modes(L)
    eq, sampled = np.zeros(nmax), np.zeros(nmax)
    for b, Yp in modes:
        var, k = KT / (EI * b ** 4), EI * b ** 4 / gamma_perp
        c2 = np.array([(np.sqrt(2 / L) * np.sum(ds * Yp * np.cos(n * np.pi * s / L))) ** 2
                       for n in range(1, nmax + 1)])
        eq += c2 * var
        sampled += c2 * var * 2 / (2 + k * dt)
    return eq, sampled, [EI * b ** 4 / gamma_perp for b, _ in modes[:nmax]]


def test_flexible_filament_bending_modes():
    """Paper section and drag (l_p = 7.05 um) on a shorter filament, L = 1 um, 8 elements, so that
    the small-deflection theory holds to ~1.5 % (measured excess of a_2, a_3 over it: ~6 % at L = 4,
    ~3 % at L = 2, i.e. proportional to L/l_p; at L = 4 with kT/10 it is < 1 %).

    Time step: relaxation rates scale as L^-4, so dt = 0.01 s (L/4)^4 = 3.9e-5 s puts every mode at the
    k dt it has at the paper's dt = 0.01 s on a 4 um filament: 0.044, 0.34, 1.3 for the first three
    eigenmodes, i.e. implicit Euler samples <a_n^2> at 0.966, 0.830, 0.592 of equilibrium.  The
    prediction accounts for it (``gittes_amplitudes``); the uncorrected a_3 is far outside its
    tolerance (the test sees the under-sampling; a_2's 15 % is about at its own).  a_1 is measured at ~7 %.
    """
    L, n_el, n_rep, burn, n_steps = 1.0, 8, 16, 60, 300
    dt = 0.01 * (L / 4.0) ** 4
    m, c, noise, p = make_problem(n_rep, n_el, L)
    eq, expected, rates = gittes_amplitudes(L, 3, dt, c.gamma_perp)
    q = np.pi * np.arange(1, 4) / L
    np.testing.assert_allclose(eq, 1 / (LP * q ** 2), rtol=1e-4)            # 0.0144, 0.0036, 0.0016 um
    rng = np.random.default_rng(3)
    # from straight: the slowest mode variance relaxes as 1 - exp(-2 k_1 t); 60 steps leave 5e-3
    for _ in range(burn):
        p.advance(dt, noise.draw(rng))
    a2 = np.empty((n_steps, n_rep, 2, 3))
    for i in range(n_steps):
        p.advance(dt, noise.draw(rng))
        a2[i] = cosine_modes(m, 3) ** 2
    measured = a2.mean(axis=(0, 1, 2))
    # a priori standard error: 2 n_rep independent (filament, plane) series of n_steps correlated
    # samples; for an AR(1) series with lag-one correlation rho = 1/(1 + k dt) (k of the dominant
    # eigenmode of the cosine mode) Var(mean x^2) = 2 sigma^4 (1 + rho^2)/(1 - rho^2)/n_steps.
    rho = 1 / (1 + np.array(rates) * dt)
    rel_se = np.sqrt(2 * (1 + rho ** 2) / (1 - rho ** 2) / (2 * n_rep * n_steps))   # ~0.07, 0.027, 0.017
    # the same from the scatter of the 16 independent replicas, for the record
    emp_se = a2.mean(axis=(0, 2)).std(axis=0, ddof=1) / np.sqrt(n_rep) / measured
    tol = 4 * rel_se + 0.015                                                  # + small-deflection allowance
    print(f"<a_n^2> measured {measured}, expected (dt) {expected}, equilibrium {eq}; "
          f"relative SE a priori {rel_se}, from replicas {emp_se}")
    assert np.all(np.abs(measured / expected - 1) < tol), (measured / expected, tol)
    assert abs(measured[2] / eq[2] - 1) > tol[2]                              # under-sampling is resolved


# --- 3b. flexible free filament: tangent correlation <t(s).t(s+u)> = exp(-u/l_p) (issue 3) ----------

def free_free_slopes(L, s, n_modes):
    """Wavenumbers beta_m (n_modes,) and slopes Y_m'(s) (n_modes, len(s)) of the free-free bending
    eigenfunctions normalised as in ``free_free_modes`` (int Y^2 ds = 1; the raw form
    cosh + cos - sig (sinh + sin) has int Y^2 = L), at arbitrary points and for many modes."""
    k = np.arange(1, n_modes + 1)
    bl = (k + 0.5) * np.pi
    bl[:6] = [brentq(lambda x: np.cos(x) * np.cosh(x) - 1.0, g - 0.3, g + 0.3) for g in bl[:6]]
    b, bl = (bl / L)[:, None], bl[:, None]
    den = 0.5 * (1 - np.exp(-2 * bl)) - np.sin(bl) * np.exp(-bl)
    sig = (0.5 * (1 + np.exp(-2 * bl)) - np.cos(bl) * np.exp(-bl)) / den
    om = (np.cos(bl) - np.sin(bl) - np.exp(-bl)) / den                # (1 - sig) e^(beta L)
    ep, em = np.exp(b * s - bl), np.exp(-b * s)
    Yp = b * (0.5 * (om * ep - (1 + sig) * em) - np.sin(b * s) - sig * np.cos(b * s))
    return b[:, 0], Yp / np.sqrt(L)


def linearized_tangent_modes(m, c):
    """Elastic eigenmodes of the implicit-Euler dynamics of a one-filament model (along x) linearized
    at its straight state: K x = lam C_h x on the position/tangent DOFs, K the element tangent
    stiffness with the rotation DOFs condensed out (the dynamics slaves them: no drag on the bending
    rotations, the spin is decoupled at the straight state), C_h the drag damping matrix.  Returns the
    rates lam (1/s) and the transverse (y, z) components of the nodal tangents of the C_h-normalised
    modes (n_modes, 2, n_nodes); the 5 rigid-body modes (3 translations, 2 rotations) are dropped."""
    K = assemble(m.ndof, m.elements.dofs, m.evaluate(True)[1])
    pmap = position_dofmap(m)
    C = assemble(m.ndof, pmap, ViscousDrag(m, c).damping_matrix_blocks())
    d = np.zeros(m.ndof, bool)
    d[np.unique(pmap)] = True
    Kc = K[np.ix_(d, d)] - K[np.ix_(d, ~d)] @ np.linalg.pinv(K[np.ix_(~d, ~d)]) @ K[np.ix_(~d, d)]
    lam, phi = eigh(Kc, C[np.ix_(d, d)])
    k1 = EI * (4.730 / m.filaments[0].length) ** 4 / c.gamma_perp          # slowest EB bending rate
    assert np.all(np.abs(lam[:5]) < 1e-6 * lam[5]) and 0.9 * k1 < lam[5] < 1.1 * k1
    full = np.zeros((m.ndof, len(lam)))
    full[d] = phi
    tdof = np.array([m.node_field_dofs(n, "t") for n in boundary_nodes(m)[0]])
    return lam[5:], full[tdof[:, 1:]].transpose(2, 1, 0)[5:]


def boundary_nodes(m):
    """Boundary (r, t) nodes of every filament in arc-length order (n_fil, n_el + 1)."""
    nodes = np.array([m.elements.nodes[f.elements] for f in m.filaments])
    return np.concatenate([nodes[:, :, 0], nodes[:, -1:, 1]], axis=1)


def pair_form(Y, j):
    """G with b^T G b = (1/2) mean over node pairs (i, i + j) of |t_perp(i) - t_perp(i + j)|^2 for
    modal coordinates b; Y = nodal tangent components of the modes (n_modes, n_planes, n_nodes)."""
    dY = Y[..., :-j] - Y[..., j:]
    return np.einsum("mkp,nkp->mn", dY, dY) / (2 * dY.shape[-1])


def pair_mean(w, Y, js):
    """sum_m w_m (1/2) mean over node pairs (i, i + j) of |dY_m|^2 for each j in js: D(u = j h) of
    independent modes with variances w and nodal tangent components Y (n_modes, n_planes, n_nodes)."""
    n = Y.shape[-1]
    return np.array([np.einsum("m,mkp->", w, (Y[..., :-j] - Y[..., j:]) ** 2) / (2 * (n - j)) for j in js])


def test_flexible_filament_tangent_correlation():
    """<t(s).t(s+u)> = exp(-u/l_p) on the paper's section, L = 1 um, 8 elements, 16 replicas and the
    dt (3.9e-5 s) of the bending-mode test.  Unit tangents r'/|r'| at the 9 nodes (the nodal tangent
    DOFs; equal to ``post.point_values`` at xi = -1, 1, checked), u = j h, h = L/8, j = 1..4 (u <= L/2),
    averaged over 300 steps, 16 replicas and the 9 - j pairs; the test compares D(u) = 1 - <t.t'>.

    Why nodes: a Hermite cubic is an exact homogeneous Euler-Bernoulli solution, so the condensed
    nodal stiffness is exact and the nodal slopes have the continuum's equilibrium law (inside an
    element the interpolant misses the bridge fluctuations): no discretization allowance is needed
    in the linear regime.  Checked: the model's linearization with GA x 1e4 gives u/l_p at the
    nodes to 2e-5 (asserted to 1e-3).

    Prediction (small deflections): 1 - t.t' = |dt_perp|^2/2 + O(D^2); implicit Euler samples a mode
    of rate lam as an AR(1) series, rho = 1/(1 + lam dt), variance kT/lam 2/(2 + lam dt), so
    D_dt(u) = sum_i kT/lam_i 2/(2 + lam_i dt) |dY_i(u)|^2/2 (pair mean).  Anchor to the closed form:
    the continuum free-free Euler-Bernoulli sum (kT/(EI beta_m^4), Y_m', both planes, 20000 modes)
    is u/l_p = the first order of 1 - exp(-u/l_p), to 1e-4 (asserted to 1e-3).  The modes used are the
    model's own linearization (element stiffness, drag C_h) with the paper's GA = 73 pN, since the
    HSR element is shear-flexible (EI/GA = 3.9e-4 um^2): shear lowers the rates of modes 3, 4 by
    3.3 %, 5.2 % and the nodal shear angles add a white-noise offset ~3e-3 (scaling as 1/GA) to the
    equilibrium D (D_eq/(u/l_p) = 1.17, 1.09, 1.06, 1.04); in the sampled D_dt this is +6.6, +3.0,
    +1.5, +1.0 % over the continuum EB sum with the same sampling factor -- below this test's
    resolution, but included.  Sampling: D_dt/(u/l_p) = 0.38, 0.63, 0.76, 0.82 (lam dt = 0.044, 0.33,
    1.25, 3.4 for modes 1-4, sampled fraction < 5 % from mode 8 on, so the modes the mesh cannot
    resolve do not matter: an Euler-Bernoulli Hermite mesh and the continuum give D_dt within 0.2 %);
    the measurement resolves the under-sampling (last assertion: 62 % at u = h).
    Second order: compared with P = 1 - exp(-D_dt) (exact in equilibrium, the WLC), allowing the whole
    second-order term, D_dt/2 relative (0.3, 1.1, 2.0, 2.9 %), for the filtered ensemble.
    Tolerance: 4 a priori SE + D_dt/2 = 9.8, 13.2, 17.9, 23.0 %, SE = 2.4, 3.0, 4.0, 5.0 % from the
    quadratic form in AR(1) modes below (scatter of the replicas: 2.2, 2.8, 3.6, 4.6 %).
    Measured D/P - 1 = -3.3, -3.6, -4.1, -4.5 % (scratch runs with other seeds: -1.2..-1.4 % with 16
    replicas, -1.9..-3.3 % with 32; a common ~-2 % is below the resolution).  Failure check (scratch,
    not committed): the noise's kT x 1.2 gives +15.4, +14.7, +13.8, +13.1 % and trips j = 1, 2;
    x 0.8 gives -22.1..-22.6 % and trips j = 1-3; x 1.1 passes (the resolution is ~10 % in kT).
    """
    L, n_el, n_rep, burn, n_steps = 1.0, 8, 16, 60, 300
    dt = 0.01 * (L / 4.0) ** 4
    h = L / n_el
    js = np.arange(1, 5)
    u = js * h
    c = DragCoefficients.cylinder(ETA, RADIUS, spin_factor=SPIN_FACTOR_DEFAULT)
    sn = np.linspace(0.0, L, n_el + 1)

    line = [np.array([[0.0, 0.0, 0.0], [L, 0.0, 0.0]])]

    # (i) continuum Euler-Bernoulli mode sum: equilibrium = u/l_p; its sampled version for the record
    beta, Yp = free_free_slopes(L, sn, 20000)
    modes, sg, _ = free_free_modes(L, 8)
    np.testing.assert_allclose(free_free_slopes(L, sg, 8)[1], [y for _, y in modes], rtol=0,
                               atol=1e-9 * np.abs(modes[-1][1]).max())
    var_eb, k_eb = KT / (EI * beta ** 4), EI * beta ** 4 / c.gamma_perp
    Y_eb = np.repeat(Yp[:, None, :], 2, axis=1)                             # two identical planes
    np.testing.assert_allclose(pair_mean(var_eb, Y_eb, js), u / LP, rtol=1e-3)
    D_eb_dt = pair_mean(var_eb * 2 / (2 + k_eb * dt), Y_eb, js)

    # (ii) the model's linearization: shear-rigid -> u/l_p at the nodes; paper's GA -> the prediction
    s0 = stiffness()
    rigid = Stiffness(s0.EA, 1e4 * s0.GA2, 1e4 * s0.GA3, s0.GIp, s0.EI2, s0.EI3)
    lam, Y = linearized_tangent_modes(BeamModel.from_polylines(line, n_el, rigid), c)
    np.testing.assert_allclose(pair_mean(KT / lam, Y, js), u / LP, rtol=1e-3)
    lam, Y = linearized_tangent_modes(BeamModel.from_polylines(line, n_el, s0), c)
    G = [pair_form(Y, j) for j in js]
    v, rho = KT / lam * 2 / (2 + lam * dt), 1 / (1 + lam * dt)
    D_eq = pair_mean(KT / lam, Y, js)                                       # with the shear offset
    D_dt = pair_mean(v, Y, js)
    assert np.all(np.abs(D_eb_dt / D_dt - 1) < 0.1)                          # shear: 6.6 % at j = 1
    P = 1 - np.exp(-D_dt)
    # a priori SE: D-hat = mean over n_rep x n_steps of b^T G b with independent AR(1) modes b_i;
    # Var = 2/(n_rep n_steps) sum_ik G_ik^2 v_i v_k (1 + rho_i rho_k)/(1 - rho_i rho_k)  (checked
    # against a synthetic AR(1) ensemble to 2 %)
    rr = np.outer(rho, rho)
    se = np.array([np.sqrt(2 * np.sum(g ** 2 * np.outer(v, v) * (1 + rr) / (1 - rr)) / (n_rep * n_steps))
                   for g in G])
    tol = 4 * se / D_dt + D_dt / 2

    m, c, noise, p = make_problem(n_rep, n_el, L)
    bn = boundary_nodes(m)
    rng = np.random.default_rng(13)
    for _ in range(burn):                    # slowest mode: variance relaxed to 5e-3 from straight
        p.advance(dt, noise.draw(rng))
    T = np.empty((n_steps, n_rep, n_el + 1, 3))
    for i in range(n_steps):
        p.advance(dt, noise.draw(rng))
        T[i] = unit(m.node_t[bn])
    for e in m.filaments[5].elements[[0, 3, 7]]:                            # the same tangents as post
        i = np.searchsorted(m.filaments[5].elements, e)
        np.testing.assert_allclose([point_values(m, e, xi)["tangent"] for xi in (-1.0, 1.0)], T[-1, 5, i:i + 2],
                                   atol=1e-12)
    tt = [np.einsum("nfpj,nfpj->nf", T[:, :, :-j], T[:, :, j:]) / (n_el + 1 - j) for j in js]
    measured = np.array([1 - x.mean() for x in tt])
    emp_se = np.array([x.mean(axis=0).std(ddof=1) / np.sqrt(n_rep) for x in tt])
    print(f"u = {u} um: D measured {measured}, predicted 1 - exp(-D_dt) {P}; D_dt/(u/l_p) {D_dt / (u / LP)}, "
          f"D_eq (shear)/(u/l_p) {D_eq / (u / LP)}, EB sampled/D_dt {D_eb_dt / D_dt}; measured/predicted - 1 "
          f"{measured / P - 1}, tolerance {tol} (rel. SE a priori {se / D_dt}, from replicas {emp_se / D_dt})")
    assert np.all(np.abs(measured / P - 1) < tol), (measured / P, tol)
    assert abs(measured[0] / (1 - np.exp(-u[0] / LP)) - 1) > tol[0]         # under-sampling is resolved

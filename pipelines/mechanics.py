"""Static equilibrium of a (partly) free network: regularized Newton and pseudo-time relaxation.

A free network's static tangent ``K`` is singular: rigid-body modes of every cluster not held by
supports, and the spin of every filament end beyond its last crosslink about its own axis (a
zero-energy mode of an isotropic section).  netforce never changes the *equilibrium* to cure that;
only the *iteration matrix* is regularized, with the filament drag matrix ``C`` (translational
anisotropic drag and spin drag about the axis, ``beamfem.brownian.ViscousDrag``) divided by a
pseudo time ``h``:

* **regularized Newton** (``newton_static``): iterate ``(K + C/h) du = -R_static(u)``.  The residual
  is the unregularized static one, so a converged state is an exact static equilibrium; ``C/h`` only
  gives the zero modes a finite pivot (where ``R_static`` has no component) and slows the
  convergence of modes with stiffness below ``c/h`` (h = 1e4 s: ~1e-6 pN/um vs > 1e-3 pN/um for a
  3 um dangling filament end).
* **pseudo-time relaxation** (``relax``): implicit Euler steps of the damped dynamics
  ``R_static(u) + C (u - u_n)/dt = 0`` (the paper's relaxation with kT = k_on = 0), the step
  growing by ``growth`` after each converged step, until the *static* residual is below the
  tolerance; robust far from equilibrium (a snap-through, the prestress of a fresh network).

Convergence is always judged on ``R_static`` at the free DOFs (forces in pN, moments in pN um;
2-norm), which is what is reported.
"""
import math
from dataclasses import dataclass

import numpy as np

from beamfem import continuation
from beamfem.assembly import Assembler
from beamfem.brownian import DragCoefficients, ViscousDrag
from beamfem.linsolve import make_solver
from beamfem.mixed import MixedStresses
from beamfem.newton import REUSE_BELOW, NewtonFailure, NewtonSettings, System, limit_rotation, newton
from pipelines.network.refine import element_rotation_angles


def static_solver(single=False):
    """The linear solver of the static stages: the tangent's symmetric part factored (Cholesky,
    else LDL^T; float32 factors if ``single``) and refined against the tangent."""
    return make_solver("auto", symmetric="refine", check_tol=1e-6, single=single)


@dataclass(frozen=True)
class RelaxState:
    """Where ``Mechanics.relax`` stands between two attempts, the model state aside: ``dt`` (s) of
    the next attempt, ``fails`` (successive failed attempts before it), ``hold`` (converged steps
    still to take before dt grows again), ``residual`` (2-norm of the static residual after the
    last converged step, or at the start, pN: the next step's convergence scale), ``stats`` (the
    statistics so far, ``relax``'s return value)."""
    dt: float
    fails: int
    hold: int
    residual: float
    stats: dict


# a pseudo-time step of ``Mechanics.relax`` is converged once the residual of its implicit Euler
# equation is below this fraction of the static residual at its start
STEP_RTOL = 0.1


def _drop(res, kt, kept):
    """Zero, in place, the vectors (n, k) and tangents (n, k, k) (or None) of the parts not ``kept``
    ((n,) bool): only those rows are written, where multiplying by ``kept`` would pass over the
    whole (n, k, k) array (39 MB per element tangent at paper scale)."""
    drop = np.flatnonzero(~kept)
    if drop.size:
        res[drop] = 0.0
        if kt is not None:
            kt[drop] = 0.0


class Mechanics:
    """Filaments + crosslinks + drag of a ``Network``, fixed DOFs, and a dead external force vector."""

    def __init__(self, net, fixed=None, solver=None, max_rotation=0.3, element_kept=None, link_kept=None,
                 mixed=True, reuse_factors=False, single=False, estimate_increment=False, tol_inc=1e-9):
        s = net.scene
        self.net = net
        self.model = m = net.model
        self.links = net.crosslinks
        c = DragCoefficients.cylinder(s.viscosity, s.drag_radius, s.spin_drag_factor)
        self.drag = ViscousDrag(m, c)
        self.fixed = np.zeros(m.ndof, bool) if fixed is None else np.asarray(fixed, bool)
        self.static_asm = Assembler(m.ndof, [m.elements.dofs] + self.links.dofmaps)
        self.full_asm = Assembler(m.ndof, [m.elements.dofs] + self.drag.dofmaps + self.links.dofmaps)
        self.masks = self.full_asm.dirichlet_masks(self.fixed)
        self.free = ~self.fixed
        # the symmetric part factored (Cholesky, else LDL^T), refined against the tangent: faster
        # than an LU of the tangent, the same answers (docs/benchmarks.md, section 10)
        self.solver = solver or static_solver(single)
        # accept an iterate whose residual passes when one solve with the last factors estimates
        # its remaining error below the increment tolerance (NewtonSettings.estimate_increment)
        self.estimate_increment = bool(estimate_increment)
        # a converging Newton iterate's tangent solved with the last factors, refined against it
        # (NewtonSettings.reuse_factorization, gated by REUSE_BELOW)
        self.reuse_factors = bool(reuse_factors)
        # the increment test of the static solves (um / rad; newton_static)
        self.tol_inc = float(tol_inc)
        self.external = np.zeros(m.ndof)
        self.rotation_dofs = self.drag.dofmaps[1].ravel()
        self.max_rotation = max_rotation
        self.length = 1.0 + float(np.abs(m.node_r[m.node_boundary]).max())
        # elements/crosslinks left out of the residual and tangent (load-free parts of a static pull,
        # ``pipelines/load_path.py``): None keeps all
        self.element_kept = None if element_kept is None else np.asarray(element_kept, bool)
        self.link_kept = None if link_kept is None else np.asarray(link_kept, bool)
        # element rotations |Psi| of the worst Newton iterate (ne,), rad, when watched (pulls: an
        # iterate near pi means the elements cannot represent the fold; pipelines/pull_continuation.py)
        self.watch_rotations = False
        self.worst_rotation = np.zeros(0)
        self.counters = {}  # Newton iterations and tangents of every solve, failed ones included
        # mixed-integration-point Newton (beamfem.mixed): tangents at stresses extrapolated from
        # the last iterate instead of those of the iterate's strains; same equilibria
        self.mixed = mixed
        self.stresses = MixedStresses(m, [m, self.links])

    def _elements(self, tangent):
        res, kt = self.model.evaluate(tangent, self.stresses.of(0) if tangent else None)
        if self.element_kept is not None:
            _drop(res, kt if tangent else None, self.element_kept)
        return res, kt

    def _links(self, tangent):
        xv, xb = self.links.evaluate(tangent, self.stresses.of(1) if tangent else None)
        if self.link_kept is not None and self.links.n:
            for v, b, k in zip(xv, xb if tangent else (None, None), self.links.grouped(self.link_kept)):
                _drop(v, b, k)
        return xv, xb

    # --- residuals ---------------------------------------------------------------------------

    def static_residual(self):
        """f_int + f_links - f_ext (ndof,), all DOFs (the fixed rows are the support reactions)."""
        res, _ = self._elements(False)
        xv, _ = self._links(False)
        return self.static_asm.vector([res] + xv) - self.external

    def residual_norms(self):
        """(2-norm, max-norm) of the static residual at the free DOFs."""
        r = self.static_residual()[self.free]
        return float(np.linalg.norm(r)), float(np.abs(r).max(initial=0.0))

    def _evaluate(self, previous, dt, tangent, anchored):
        res, kt = self._elements(tangent)
        prev = previous if anchored else self.model.state()
        dv, db = self.drag.evaluate(prev, dt, tangent)
        xv, xb = self._links(tangent)
        R = self.full_asm.vector([res] + dv + xv) - self.external
        K = self.full_asm.matrix([kt] + db + xb) if tangent else None
        return R, K

    def _limit(self, du):
        return limit_rotation(du, self.rotation_dofs, self.max_rotation)

    def _apply(self, du):
        self.model.apply_increment(du)
        if self.watch_rotations:
            a = element_rotation_angles(self.model)
            if a.max() > self.worst_rotation.max(initial=0.0):
                self.worst_rotation = a

    def _newton(self, evaluate, scale, tol_res, max_iter, redo_ordinary=True, tol_inc=None, reuse_first=False,
                stall_after=None):
        """``beamfem.newton.newton`` on ``evaluate`` with this network's masks, solver, limit and
        (if ``mixed``) mixed stresses; iterations or NewtonFailure.  ``reuse_first`` (with
        ``reuse_factors``): the solve's first tangent on the last solve's factors;
        ``stall_after``: ``NewtonSettings.stall_after``."""
        settings = NewtonSettings(tol_res=tol_res, tol_inc=self.tol_inc if tol_inc is None else tol_inc,
                                  max_iter=max_iter,
                                  reuse_factorization=self.reuse_factors, reuse_below=REUSE_BELOW,
                                  estimate_increment=self.estimate_increment,
                                  reuse_first=self.reuse_factors and reuse_first, stall_after=stall_after)
        m = self.model
        system = System(evaluate, self._apply, m.state, m.set_state, self.masks, self.solver, scale,
                        self.length, self._limit, self.stresses)
        return newton(system, settings, self.counters, mixed=self.mixed, redo_ordinary=redo_ordinary)

    # --- solvers -----------------------------------------------------------------------------

    def newton_static(self, h, scale, tol_res, max_iter=25, redo_ordinary=True, stall_after=None):
        """Regularized Newton (iteration matrix K + C/h, residual R_static); iterations or NewtonFailure.

        ``redo_ordinary``: a failed mixed solve is redone with ordinary Newton from its start (else
        its failure is the solve's); ``stall_after``: an attempt whose residual has not once fallen
        below its start's after that many updates fails there (``NewtonSettings.stall_after``)."""
        return self._newton(lambda tangent=True: self._evaluate(None, h, tangent, anchored=False),
                            scale, tol_res, max_iter, redo_ordinary, stall_after=stall_after)

    def step(self, dt, scale, tol_res, max_iter=25, tol_inc=1e-9, redo_ordinary=True, reuse_first=False):
        """One implicit Euler step of the damped dynamics (no noise); iterations or NewtonFailure.

        Converged when ||R|| <= tol_res * scale and the last increment is below ``tol_inc`` (um /
        rad; inf: the residual test alone).  ``reuse_first``: the step's first tangent on the last
        solve's factors (``NewtonSettings.reuse_first``; only for a step that no resume starts)."""
        previous = self.model.state()
        return self._newton(lambda tangent=True: self._evaluate(previous, dt, tangent, anchored=True),
                            scale, tol_res, max_iter, redo_ordinary=redo_ordinary, tol_inc=tol_inc,
                            reuse_first=reuse_first)

    def relax(self, scale, tol_res, dt0=0.01, growth=4.0, h_newton=1.0e4, max_steps=400, max_halvings=12,
              max_iter=25, on_step=None, step_tol_res=None, step_max_iter=None, step_rtol=STEP_RTOL,
              start=None, on_resume_point=None):
        """Pseudo-time relaxation to static equilibrium (||R_static|| <= tol_res * scale).

        Implicit Euler steps in pseudo-time under ``continuation.advance`` (open-ended: it ends when
        the static residual passes): dt starts at dt0, is multiplied by ``growth`` after every
        converged step up to ``h_newton`` and halved (state restored) after a failed one
        (``max_halvings`` successive failures at most; after a failure dt is kept for 3 converged
        steps before it grows again); once dt reaches ``h_newton`` a regularized Newton solve is
        tried after each step.  Returns a dict of statistics; raises ``NewtonFailure`` when
        ``max_steps`` or ``max_halvings`` are exhausted.

        ``step_tol_res`` / ``step_max_iter`` (default ``tol_res`` / ``max_iter``): Newton tolerance
        and iteration cap of the pseudo-time steps.  Only the end state must be an equilibrium: a
        step is a path towards it, so it may be solved loosely, and a step that needs many
        iterations is too long and better halved early; the final static residual is still
        checked against ``tol_res``.

        ``step_rtol`` (default ``STEP_RTOL``): a pseudo-time step is converged once the residual of
        its implicit Euler equation is below ``step_rtol`` times the static residual at its start
        (no increment test), and a step whose mixed Newton fails is halved at once (no ordinary
        redo): each step is solved to the relative accuracy that the path to the equilibrium needs,
        not to the end tolerance.  ``None``: every step converged to ``step_tol_res`` (default
        ``tol_res``) with the increment test, a failed mixed solve redone ordinary (the two
        compared: docs/benchmarks.md, section 15).

        ``on_step(steps, dt, residual)``: after every converged step.  ``on_resume_point(state)``:
        a ``RelaxState`` each time the model holds the state that the next attempt starts from
        (after every attempt that does not end the relaxation); ``start``: such a state, the model
        set to the state it was taken with, to continue from (the same attempts follow as in the
        run it was taken from: each depends on the model state and ``start`` alone).
        """
        step_tol = tol_res if step_tol_res is None else max(step_tol_res, tol_res)
        step_iter = max_iter if step_max_iter is None else step_max_iter
        target = tol_res * scale
        if start is None:
            start = RelaxState(dt0, 0, 0, self.residual_norms()[0],
                               {"steps": 0, "iterations": 0, "halvings": 0, "pseudo_time": 0.0, "newton_finish": False})
            if start.residual <= target:
                return start.stats
        rn = [start.residual]  # the static residual after the last converged step: the next step's scale
        ended = {"newton_finish": False, "converged": False}

        def attempt(trial):
            if step_rtol is None:
                return self.step(trial.step, scale, step_tol, step_iter)
            return self.step(trial.step, max(rn[0], 1e-300), step_rtol, step_iter, tol_inc=np.inf,
                             redo_ordinary=False)

        def done(trial, reached):
            rn[0], _ = self.residual_norms()
            if on_step is not None:
                on_step(reached.steps, trial.step, rn[0])
            if rn[0] <= target:
                ended["converged"] = True
                return 0
            if trial.step >= h_newton:
                saved = self.model.state()
                try:
                    iterations = self.newton_static(h_newton, scale, tol_res, max_iter)
                    ended["converged"] = ended["newton_finish"] = True
                    return iterations
                except NewtonFailure:
                    self.model.set_state(saved)
            return None

        def halvings_exhausted(trial, err):
            raise NewtonFailure(f"pseudo-time relaxation failed: {max_halvings} successive halvings, "
                                f"dt = {trial.step:.3g} s, residual {rn[0]:.3e}")

        def stats(r):
            return {"steps": r.steps, "iterations": r.iterations, "halvings": r.cuts, "pseudo_time": r.value,
                    "newton_finish": ended["newton_finish"]}

        def resume_point(r):
            if on_resume_point is not None:
                on_resume_point(RelaxState(r.step, r.fails, r.hold, rn[0], stats(r)))
        # after a failure dt is halved and kept for 3 converged steps, then grows by ``growth`` after
        # every converged step up to h_newton; at most max_halvings failures in a row
        steps = continuation.Steps(start.dt, cut=0.5, max_cuts_in_row=max_halvings, grow=growth,
                                   max_step=h_newton, snap=None, hold=3, max_steps=max_steps)
        s = start.stats
        resumed = continuation.Reached(s["pseudo_time"], s["iterations"], s["steps"], s["halvings"], step=start.dt,
                                       fails=start.fails, hold=start.hold)
        r = continuation.advance(attempt, 0.0, math.inf, steps, self.model.state, self.model.set_state, done=done,
                                 last_resort=halvings_exhausted, start=resumed, on_point=resume_point)
        if not ended["converged"]:
            raise NewtonFailure(f"pseudo-time relaxation: residual {rn[0]:.3e} above {target:.3e} after {max_steps} steps")
        return stats(r)

    def solve_static(self, scale, tol_res, h=1.0e4, max_iter=25, **relax_options):
        """Static equilibrium at the current external force: regularized Newton, then (if that
        fails) pseudo-time relaxation from the same start.  Returns (iterations, method)."""
        saved = self.model.state()
        try:
            return self.newton_static(h, scale, tol_res, max_iter), "newton"
        except NewtonFailure:
            self.model.set_state(saved)
        st = self.relax(scale, tol_res, h_newton=h, max_iter=max_iter, **relax_options)
        return st["iterations"], "relax"

    # --- results -----------------------------------------------------------------------------

    def elastic_energy(self):
        """Filament + crosslink elastic energy, aJ (= pN um)."""
        return float(self.model.element_energies().sum() + (self.links.forces()[0].sum() if self.links.n else 0.0))

"""Overdamped (Brownian) dynamics: implicit Euler with full Newton and adaptive step halving.

At every step ``t_n -> t_n + dt`` the state ``u_{n+1}`` solves
``R = f_int(u) + f_visc(u; u_n, dt) + f_links(u) - f_noise - f_ext = 0``
(inertia neglected; translational velocities by difference, angular ones from the relative
rotation).  The tangent is ``K_int + K_visc + K_links``.  Thermal forces are computed once per
*base* step from the state at its start and kept fixed during Newton and during refined sub-steps
(the same impulse over the interval, as 4C reuses its random numbers): a failed step is repeated
with the same noise, never redrawn.

Adaptive step (``advance``): on Newton failure the sub-step is halved and retried; after
``restore_after`` consecutive converged sub-steps at a level the sub-step is doubled again (when
that stays aligned with the base step); below ``dt_min`` a ``StepError`` names the time.
"""
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from beamfem.assembly import Assembler
from beamfem.linsolve import make_solver
from beamfem.mixed import MixedStall, MixedStresses
from beamfem.newton import NewtonFailure, NewtonSettings, newton, sweep_increments


class StepError(RuntimeError):
    """A time step could not be converged even at the smallest allowed sub-step."""


@dataclass
class StepSettings:
    max_halvings: int = 10
    restore_after: int = 4
    max_rotation: float = 0.3  # rad per Newton iteration; longer increments are scaled down
    # position/tangent sweeps (``BrownianProblem.sweep``) only after an update that turned some
    # triad by more than this (rad): the stretch they remove is ~EA dtheta^2 / 2
    sweep_min_rotation: float = 0.01
    # tol_inc 1e-6 um/rad: near convergence the Newton increment of these stiff tangents is set
    # by round-off in R (increments of ~1e-7 um measured at ||R|| below the target), so a
    # tighter 1e-9 costs 1-2 extra iterations per step; the residual test (tol_res) is unchanged and, with
    # Newton's quadratic convergence, the state changed by <= 1.7e-12 um after 30 steps of a
    # paper-density sub-box (thermal displacement per step ~0.1 um), same crosslinks over 1.5 s
    # (docs/benchmarks.md, issue-3 section)
    newton: NewtonSettings = field(default_factory=lambda: NewtonSettings(tol_res=1e-8, tol_inc=1e-6, max_iter=12))
    # mixed-integration-point Newton (``beamfem.mixed``): tangents at stresses extrapolated from
    # the last iterate; on a paper-density sub-box 0.73x the Newton iterations of ordinary Newton
    # over 1.5 s, same network (docs/benchmarks.md, issue-3 section)
    mixed: bool = True


class BrownianProblem:
    """Filaments (HSR), drag, optional noise and optional extra force terms (crosslinks).

    extra: objects with ``dofmaps`` (list of (n, nd) arrays) and ``evaluate(tangent)`` returning
    (vectors, blocks) for them; ``rebuild()`` must be called when their DOF maps change.
    """

    def __init__(self, model, drag, noise=None, fixed=None, extra=(), solver=None, settings=None):
        self.model = model
        self.drag = drag
        self.noise = noise
        self.extra = list(extra)
        self.fixed = np.zeros(model.ndof, bool) if fixed is None else fixed
        self.solver = solver or make_solver("auto")
        self.settings = settings or StepSettings()
        self.sweep_solver = None  # created on the first sweep
        rt = np.zeros(model.ndof, bool)
        for i in np.nonzero(model.node_boundary)[0]:
            rt[model.node_field_dofs(i, "r")] = True
            rt[model.node_field_dofs(i, "t")] = True
        self.sweep_dofs = np.nonzero(rt & ~np.asarray(self.fixed, bool))[0]  # free (r, t), sorted
        self.noise_force = np.zeros(model.ndof)
        self.external = np.zeros(model.ndof)
        stressed = [x for x in self.extra if hasattr(x, "strains")]
        self._stressed = {id(x): i + 1 for i, x in enumerate(stressed)}
        self.mixed = MixedStresses(model, [model] + stressed)
        self.mixed_restarts = 0  # mixed solves that stalled or failed and were redone ordinary
        self.rebuild()

    def rebuild(self):
        """(Re)build the sparse pattern after the set of extra elements changed."""
        maps = [self.model.elements.dofs] + self.drag.dofmaps
        for x in self.extra:
            maps += list(x.dofmaps)
        self.assembler = Assembler(self.model.ndof, maps)
        self.rotation_dofs = self.drag.dofmaps[1].ravel()
        self.masks = self.assembler.dirichlet_masks(self.fixed)
        self._ss = None  # the K_ss gather index of this pattern, built on the first sweep

    def _evaluate(self, previous, dt, tangent):
        mix = self.mixed
        res, kt = self.model.evaluate(tangent, mix.of(0) if tangent else None)
        vecs, blocks = [res], [kt]
        dv, db = self.drag.evaluate(previous, dt, tangent)
        vecs += dv
        blocks += db if tangent else []
        for x in self.extra:
            i = self._stressed.get(id(x))
            if i is None:
                xv, xb = x.evaluate(tangent)
            else:
                xv, xb = x.evaluate(tangent, mix.of(i) if tangent else None)
            vecs += xv
            blocks += xb if tangent else []
        R = self.assembler.vector(vecs) - self.noise_force - self.external
        return R, (self.assembler.matrix(blocks) if tangent else None)

    def set_noise(self, normals, dt_base):
        """Thermal force vector for a base step from standard normals (None: no noise)."""
        if normals is None or self.noise is None:
            self.noise_force = np.zeros(self.model.ndof)
        else:
            f = self.noise.element_forces(normals, dt_base)
            self.noise_force = _scatter(self.model.ndof, self.noise.dofmap, f)
        self.noise_force[self.fixed] = 0.0

    def step(self, dt):
        """One implicit Euler step of size dt from the current state (NewtonFailure on failure)."""
        previous = self.model.state()
        scale = max(float(np.linalg.norm(self.noise_force)), float(np.linalg.norm(self.external)),
                    _force_scale(self.model))
        length = 1.0 + float(np.abs(self.model.node_r[self.model.node_boundary]).max())
        evaluate = lambda tangent=True: self._evaluate(previous, dt, tangent)  # noqa: E731
        sweep = None
        if self.settings.newton.rt_sweeps > 0:
            sweep = lambda K, R, du, n, fresh: self.sweep(evaluate, K, R, du, n)  # noqa: E731
        args = (self.masks, self.solver, scale, self.settings.newton, length, self._limit)
        if self.settings.mixed and sweep is None:  # (sweeps move the state past the extrapolation)
            return self._mixed_newton(evaluate, args, previous)
        return newton(evaluate, self.model.apply_increment, *args, sweep=sweep)

    def _mixed_newton(self, evaluate, args, previous):
        """Newton with the mixed-integration-point tangents (``beamfem.mixed``); a stalled or
        failed attempt is redone ordinary from ``previous``, its iterations counted."""
        mix = self.mixed
        free = ~np.asarray(self.fixed, bool)

        def apply(du):
            mix.update(du)
            self.model.apply_increment(du)

        def watched(tangent=True):
            R, K = evaluate(tangent)
            if not tangent:
                mix.watch(float(np.linalg.norm(R[free])))
            return R, K
        mix.reset()
        spent = {}
        try:
            return newton(watched, apply, *args, counters=spent)
        except (MixedStall, NewtonFailure):
            self.model.set_state(previous)
            self.mixed_restarts += 1
        finally:
            mix.reset()
        return spent.get("iterations", 0) + newton(evaluate, self.model.apply_increment, *args)

    def sweep(self, evaluate, K, R, du, n):
        """Position/tangent sweeps after a Newton update (``beamfem.newton`` docstring); optional.

        Off by default (``NewtonSettings.rt_sweeps`` = 0): on a paper-density sub-box two sweeps per
        iteration cut the factorizations of K by 20-30 % but cost more CPU in total (K_ss
        factorization + one residual per sweep), and one or three sweeps made Newton cycle and
        halve steps (docs/benchmarks.md, issue-3 section).

        A Newton update rotates the triads by finite angles but moves positions and tangents
        linearly, so an element turned by ``dtheta`` is stretched by ``~dtheta^2 / 2`` and the
        residual jumps by ``~EA dtheta^2 / 2``; in a Brownian step at dt = 0.01 s the first update
        turns element ends by 0.3-0.8 rad (the fast bending modes re-equilibrate within a step),
        and full Newton zigzags (the residual grows 5-15x on every other iteration).  At fixed
        triads the strain ``Lambda^T r' - Gamma_0`` is linear in (r, t), so solving
        ``K_ss d = -R_s`` on the free (r, t) DOFs removes the stretch.  ``K_ss`` is the (r, t)
        block of the iteration's tangent K, crosslinks included, gathered from ``K.data`` through
        an index built with the pattern, and factorized by its own solver (its analysis is reused
        while the pattern stands).  At paper scale K_ss has 25 020 unknowns and 0.78 M entries
        (K: 47 538, 2.47 M) and its PARDISO factorization costs ~0.3x that of K.  (Dropping the
        crosslinks from K_ss -- one dense block per filament, a few ms -- was measured to lose
        the whole gain as soon as one crosslink exists: the sweep then stretches the linker, the
        global residual grows, and the sweep is rejected.)  Each sweep is kept only if it
        lowers ||R||; the sweeps stop when ||R|| falls by less than half.  Returns
        (R, total increment du + sum d).
        """
        sel = self.sweep_dofs
        if sel.size == 0 or float(np.abs(du[self.rotation_dofs]).max(initial=0.0)) <= self.settings.sweep_min_rotation:
            return R, du
        if self._ss is None:  # K_ss pattern and where its entries sit in K.data (once per pattern)
            insel = np.zeros(self.model.ndof, bool)
            insel[sel] = True
            a = self.assembler
            take = np.nonzero(insel[a.row_of_entry] & insel[a.indices])[0]
            local = np.full(self.model.ndof, -1, np.int64)
            local[sel] = np.arange(sel.size)
            counts = np.bincount(local[a.row_of_entry[take]], minlength=sel.size)
            self._ss = (take, local[a.indices[take]].astype(np.int32),
                        np.concatenate([[0], np.cumsum(counts)]).astype(np.int32))
        take, indices, indptr = self._ss
        Kss = sp.csr_matrix((K.data[take], indices, indptr), shape=(sel.size, sel.size))
        if self.sweep_solver is None:
            self.sweep_solver = make_solver("auto")
        try:
            self.sweep_solver.factorize(Kss)
        except np.linalg.LinAlgError:
            return R, du
        return sweep_increments(self.model, evaluate, self.sweep_solver.solve, R, du, sel, self.masks[2], n)

    def _limit(self, du):
        """Scale an increment whose largest rotation exceeds ``max_rotation`` (free spin modes)."""
        big = float(np.abs(du[self.rotation_dofs]).max(initial=0.0))
        cap = self.settings.max_rotation
        return du * (cap / big) if big > cap else du

    def advance(self, dt, normals=None, time=0.0):
        """Advance by dt with halving on failure; noise from ``normals`` kept over all sub-steps.

        Returns {"iterations", "substeps", "min_dt"}.
        """
        self.set_noise(normals, dt)
        level, done, ok_in_row, iters, subs, min_dt = 0, 0.0, 0, 0, 0, dt
        s = self.settings
        while done < dt * (1 - 1e-12):
            h = dt / 2 ** level
            h = min(h, dt - done)
            saved = self.model.state()
            try:
                iters += self.step(h)
            except NewtonFailure as err:
                self.model.set_state(saved)
                level += 1
                ok_in_row = 0
                if level > s.max_halvings:
                    raise StepError(f"time step at t = {time + done:.6g} s did not converge with sub-step "
                                    f"{dt / 2 ** s.max_halvings:.3g} s ({s.max_halvings} halvings of {dt:g} s): {err}") from None
                continue
            done += h
            subs += 1
            min_dt = min(min_dt, h)
            ok_in_row += 1
            if level > 0 and ok_in_row >= s.restore_after and abs((done / (2 * h)) - round(done / (2 * h))) < 1e-9:
                level -= 1
                ok_in_row = 0
        return {"iterations": iters, "substeps": subs, "min_dt": min_dt}


def _scatter(ndof, dofmap, vals):
    out = np.zeros(ndof)
    np.add.at(out, dofmap.ravel(), vals.ravel())
    return out


def _force_scale(model):
    """A force scale (pN) for the residual test when no load or noise is present: EI / L^2 of the stiffest element."""
    el = model.elements
    return float(np.max(el.cm[:, 1:] / el.l[:, None] ** 2))

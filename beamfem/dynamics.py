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

from beamfem import continuation
from beamfem.assembly import Assembler
from beamfem.linsolve import make_solver
from beamfem.mixed import MixedStresses
from beamfem.newton import NewtonSettings, System, limit_rotation, newton


class StepError(RuntimeError):
    """A time step could not be converged even at the smallest allowed sub-step."""


@dataclass
class StepSettings:
    max_halvings: int = 10
    restore_after: int = 4
    max_rotation: float = 0.3  # rad per Newton iteration; longer increments are scaled down
    # tol_inc 1e-6 um/rad: near convergence the Newton increment of these stiff tangents is set
    # by round-off in R (~1e-7 um at ||R|| below the target), so a tighter tolerance only adds
    # iterations; the residual test (tol_res) is unchanged and, with Newton's quadratic
    # convergence, the state is that of a tighter tol_inc to far below the thermal displacement
    # of a step (~0.1 um) (docs/benchmarks.md, section 6)
    newton: NewtonSettings = field(default_factory=lambda: NewtonSettings(tol_res=1e-8, tol_inc=1e-6, max_iter=12))
    # mixed-integration-point Newton (``beamfem.mixed``): tangents at stresses extrapolated from
    # the last iterate; fewer Newton iterations than ordinary Newton, same network
    # (docs/benchmarks.md, section 6)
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
        """One implicit Euler step of size dt from the current state (NewtonFailure on failure);
        returns the Newton iterations, those of a mixed attempt redone ordinary included."""
        m = self.model
        previous = m.state()
        scale = max(float(np.linalg.norm(self.noise_force)), float(np.linalg.norm(self.external)),
                    _force_scale(m))
        length = 1.0 + float(np.abs(m.node_r[m.node_boundary]).max())
        system = System(lambda tangent=True: self._evaluate(previous, dt, tangent), m.apply_increment,
                        m.state, m.set_state, self.masks, self.solver, scale, length, self._limit, self.mixed)
        spent = {}
        try:
            newton(system, self.settings.newton, spent, mixed=self.settings.mixed)
        finally:
            self.mixed_restarts += spent.get("mixed_restarts", 0)
        return spent["iterations"]

    def _limit(self, du):
        """Scale an increment whose largest rotation exceeds ``max_rotation`` (free spin modes)."""
        return limit_rotation(du, self.rotation_dofs, self.settings.max_rotation)

    def advance(self, dt, normals=None, time=0.0):
        """Advance by dt with halving on failure; noise from ``normals`` kept over all sub-steps.

        ``continuation.advance`` in time from 0 to dt: a failed sub-step is halved, down to
        ``dt / 2^max_halvings``; after ``restore_after`` converged sub-steps in a row it doubles
        (up to dt) if the time reached is a multiple of the doubled sub-step.
        Returns {"iterations", "substeps", "min_dt"}.
        """
        self.set_noise(normals, dt)
        s = self.settings

        def give_up(trial, err):
            raise StepError(f"time step at t = {time + trial.start:.6g} s did not converge with sub-step "
                            f"{dt / 2 ** s.max_halvings:.3g} s ({s.max_halvings} halvings of {dt:g} s): {err}") from None
        steps = continuation.Steps(dt, min_step=dt / 2 ** s.max_halvings, grow_after=s.restore_after, max_step=dt,
                                   align=True, snap=None)
        r = continuation.advance(lambda trial: self.step(trial.step), 0.0, dt, steps, self.model.state,
                                 self.model.set_state, until=dt * (1 - 1e-12), last_resort=give_up)
        return {"iterations": r.iterations, "substeps": r.steps, "min_dt": min(dt, r.min_step)}


def _scatter(ndof, dofmap, vals):
    out = np.zeros(ndof)
    np.add.at(out, dofmap.ravel(), vals.ravel())
    return out


def _force_scale(model):
    """A force scale (pN) for the residual test when no load or noise is present: EI / L^2 of the stiffest element."""
    el = model.elements
    return float(np.max(el.cm[:, 1:] / el.l[:, None] ** 2))

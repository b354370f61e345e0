"""The nonlinear solve of every stage: full Newton-Raphson on a ``Problem``, optionally with the
mixed-integration-point tangents first (``beamfem.mixed``).  The steppers around it cut their
step on a ``NewtonFailure``: ``continuation.advance`` (the load stepping of
``static.solve_static``, the BD time steps of ``dynamics.BrownianProblem.advance``, the load
levels, the dynamic ramp and the damped equilibration of ``pipelines``) and the pseudo-time
relaxation of ``pipelines.mechanics``.

A ``Problem`` is what ``newton`` needs of a nonlinear system (``StaticProblem`` is one; a solve
whose residual depends on the step, such as an implicit Euler step, passes a ``System`` built from
callables):

* ``evaluate(tangent) -> (R (ndof,), K CSR or None)`` at the current state (pN, pN um; pN/um ...);
* ``apply_increment(du)``: ``u <- u + du`` (triads rotated by the rotation-vector part);
* ``state()`` / ``set_state(s)``: a copy of the state / restore it (the mixed attempt's restart);
* ``masks``: Dirichlet masks of the fixed DOFs (``Assembler.dirichlet_masks``); with their ``free``
  (``assembly.FreeDofs``) each Newton system is that of the free DOFs alone, the fixed increments zero;
* ``solver``: a linear solver (``factorize(K[, reuse])``, ``solve(b)``);
* ``scale``: a force norm (pN) of the problem, the residual test's unit; ``length`` (um): a length
  scale of the round-off test;
* ``limit``: None or ``limit(du) -> du`` shortening an increment (a trust region on nearly free
  spin modes);
* ``stresses``: None or the problem's ``mixed.MixedStresses`` (its ``evaluate`` reads
  ``stresses.of(i)`` for the tangent), used by ``newton(..., mixed=True)``;
* ``sweep``: None or ``sweep(K, R, du, n, fresh) -> (R, du)``, the position/tangent sweeps below,
  used when ``settings.rt_sweeps`` > 0.

Convergence needs both ``||R_free||_2 <= tol_res * scale`` (``scale`` a force norm of the problem)
and ``||du||_inf <= tol_inc`` (um / rad) of the last increment, as 4C's TOLRES / TOLDISP do; a state
that already satisfies the residual test needs no iteration.  Divergence (non-finite numbers, or a
residual growing by ``diverge_factor`` over the first one), a failed linear solve, exhaustion of
``max_iter`` and, with ``stall_after``, that many updates without one residual below the start's
raise ``NewtonFailure`` so that the caller can cut the step.

Mixed then ordinary (``newton(..., mixed=True)``): the solve runs first with the tangents at the
stresses that ``problem.stresses`` extrapolates from the last iterate, watching the residual
(``MixedStresses.watch``); if that attempt stalls (``MixedStall``) or fails, the state is restored
to the solve's start and the solve is redone with ordinary Newton (``counters["mixed_restarts"]``
counts these), or, with ``redo_ordinary=False``, the failure is the solve's.

Estimated increment (``estimate_increment``): the increment test looks at the *last* update, which
measures the error of the iterate *before* it; once Newton converges quadratically the iterate after
it is far closer, so a residual already below its target would otherwise pay one more tangent and
factorization only to confirm it.  With this option an iterate whose residual passes but whose last
increment does not is given one solve with the factors at hand, ``d = K_last^-1 (-R)`` (the
quasi-Newton estimate of its remaining error, a solve costing ~1/10 of a factorization at paper
scale, done only to a relative residual of ``ESTIMATE_RTOL``); it is accepted if ``||d||_inf <= tol_inc``, and ``d`` is not applied.  Otherwise the
iteration goes on as usual (the solve is lost).

Reused factors (``reuse_factorization``): a tangent goes to ``solver.factorize(K, reuse=True)``,
which keeps the factors at hand and refines against K with them, factoring K only when that
refinement stalls; offered for the tangents of a converging iterate (``reuse_below``) and, with
``reuse_first``, for a solve's first tangent, whose state is the last solve's converged one (a
time step later): the factors at hand are then those of the last solve.  A solve's answer then
depends on the factors it finds, so a stage that resumes from checkpoints passes ``reuse_first``
only to solves that no resume can start (``pipelines/checkpoint.py``, ``resume_point``).

Round-off floor: the residual cannot drop below about ``eps * EA`` (the force terms cancel
``Lambda^T r' - Gamma_0``), which for stiff sections can exceed ``tol_res * scale``.  An iterate
whose increment is at round-off level (``||du||_inf <= tol_stall * length``) with a residual within
``stall_factor`` of the target is therefore accepted as converged: no further iteration can move it.

Position/tangent sweeps (``rt_sweeps`` > 0, with a ``sweep`` callback, e.g.
``StaticProblem.sweep``): a Newton update adds the linearized displacement to the positions while
it rotates the triads by finite angles, so an element rotated by ``dtheta`` is stretched by
``~dtheta^2 / 2`` and the residual jumps to ``~EA dtheta^2 / 2`` (1e6 times the load increment on
the EA/EI = 1e8 elastica); the next tangent then carries that fictitious tension and Newton
zigzags.  For fixed triads the force residual is *linear* in the positions and tangents (the
strain ``Gamma = Lambda^T r' - Gamma_0`` is linear in r' = H(r, t)), so after each update up to
``rt_sweeps`` solves with the (r, t) block ``K_ss`` of the iteration's tangent,
``K_ss d = -R_s``, remove that stretch (each sweep is kept only if it lowers ||R||; they stop
when ||R|| falls by less than half).  The increment tested against ``tol_inc`` is then the
iteration's total increment (Newton step plus sweeps).  The block is that of the tangent before the
update, so a sweep contracts the stretch by ~|dtheta| only; ``rt_fresh_first`` re-evaluates the
tangent at the updated triads for the sweeps after the first update of a solve (the predictor,
whose rotation increment is the largest), where the block is then exact: one more tangent per
solve, for fewer Newton iterations per load step (docs/benchmarks.md, section 1).
"""
import contextlib
from dataclasses import dataclass

import numpy as np

from beamfem.assembly import apply_dirichlet_scaled
from beamfem.linsolve import CheckedSolver
from beamfem.mixed import MixedStall


# the gate used by the pipelines' reuse of factors (``NewtonSettings.reuse_below``): a looser gate
# tries the old factors on more iterates without serving more of them, a tighter one serves fewer
# (docs/benchmarks.md, section 6)
REUSE_BELOW = 0.03


class NewtonFailure(RuntimeError):
    """Newton did not converge (the caller decides: cut the step, or report)."""


@dataclass
class NewtonSettings:
    tol_res: float = 1e-8
    tol_inc: float = 1e-10
    max_iter: int = 25
    diverge_factor: float = 1e8
    tol_stall: float = 1e-13
    stall_factor: float = 1e4
    rt_sweeps: int = 0
    rt_fresh_first: bool = False
    # after the first iteration, give the solver each new tangent with factorize(K, reuse=True):
    # a refine-mode CheckedSolver then solves with the previous factors refined against K, and
    # factors K only when that stalls (full Newton steps, fewer factorizations)
    reuse_factorization: bool = False
    # ... but only when the last update cut the residual to at most this fraction of the one before
    # (a converging iterate, whose tangent is near the last factored one); inf: always
    reuse_below: float = float("inf")
    # accept an iterate whose residual passes when one solve with the last factors estimates its
    # remaining error below tol_inc (module docstring)
    estimate_increment: bool = False
    # with reuse_factorization, the solve's first tangent too goes to factorize(K, reuse=True):
    # the factors at hand are those of the last solve (the previous time step), whose last
    # iterate is the state this solve starts from
    reuse_first: bool = False
    # fail an attempt whose residual has not once fallen below its start residual after this many
    # updates (None: run to max_iter): at hard pull levels such attempts ran all 25 iterations at
    # 1e7-1e9 times the target (docs/benchmarks.md, section 33)
    stall_after: int | None = None


@dataclass
class System:
    """A ``Problem`` (module docstring) from callables: for solves whose residual depends on the
    step (an implicit Euler step's previous state and dt), built per solve."""
    evaluate: object
    apply_increment: object
    state: object
    set_state: object
    masks: tuple
    solver: object
    scale: float
    length: float = 1.0
    limit: object = None
    stresses: object = None
    sweep: object = None


_observers = []  # callbacks of ``observe``


@contextlib.contextmanager
def observe(callback):
    """Call ``callback(iteration, residual_norm, target)`` at every Newton iterate of every solve
    while the context is open (a progress display; beamfem itself never prints)."""
    _observers.append(callback)
    try:
        yield
    finally:
        _observers.remove(callback)


def newton(problem, settings=NewtonSettings(), counters=None, mixed=False, redo_ordinary=True):
    """Solve ``R(u) = 0`` for a ``Problem`` from its current state; return the iteration count of
    the attempt that converged.

    mixed: first an attempt with the mixed-integration-point tangents of ``problem.stresses``,
    redone ordinary from the start state after a ``MixedStall`` or ``NewtonFailure`` (with
    ``redo_ordinary`` False that failure is raised as a ``NewtonFailure``, the state restored).
    counters: dict accumulating ``iterations`` (updates made) and ``tangents`` of every attempt,
    failed ones included, and ``mixed_restarts``.
    """
    counters = {} if counters is None else counters
    if mixed:
        saved = problem.state()
        try:
            return _attempt(problem, settings, counters, problem.stresses)
        except (MixedStall, NewtonFailure) as err:
            problem.set_state(saved)
            if not redo_ordinary:
                raise NewtonFailure(f"mixed Newton: {err}") from None
            counters["mixed_restarts"] = counters.get("mixed_restarts", 0) + 1
    return _attempt(problem, settings, counters, None)


def _attempt(problem, settings, counters, stresses):
    """One Newton solve, mixed if ``stresses`` (a ``MixedStresses``) is given, else ordinary."""
    if stresses is None:
        evaluate, apply_increment = problem.evaluate, problem.apply_increment
    else:
        evaluate, apply_increment = _mixed_callbacks(problem, stresses)
    if problem.stresses is not None:
        problem.stresses.reset()  # the first tangent of a solve is the ordinary one
    try:
        return _iterate(problem, evaluate, apply_increment, settings, counters)
    except np.linalg.LinAlgError as err:  # LinearSolverError: an ill-conditioned iteration matrix
        raise NewtonFailure(f"linear solve failed: {err}") from None
    finally:
        if problem.stresses is not None:
            problem.stresses.reset()


def _mixed_callbacks(problem, stresses):
    """``problem``'s evaluate and apply_increment for a mixed attempt: each residual's norm at the
    free DOFs goes to ``stresses.watch``, each increment to ``stresses.update`` before it is applied."""
    free = []  # the free DOFs' mask, made at the first residual

    def evaluate(tangent):
        R, K = problem.evaluate(tangent)
        if not tangent:
            if not free:
                free.append(np.ones(R.shape[0], bool))
                free[0][problem.masks[2]] = False
            stresses.watch(float(np.linalg.norm(R[free[0]])))
        return R, K

    def apply_increment(du):
        stresses.update(du)
        problem.apply_increment(du)
    return evaluate, apply_increment


def _iterate(problem, evaluate, apply_increment, settings, counters):
    """Iterate ``u <- u + du`` with ``K du = -R`` until converged (module docstring)."""
    masks, solver, limit = problem.masks, problem.solver, problem.limit
    sweep = problem.sweep if settings.rt_sweeps > 0 else None
    if hasattr(solver, "start_solve"):
        solver.start_solve()
    fixed = masks[2]
    # the system of the free DOFs alone (``assembly.FreeDofs``), if the masks have it
    free = getattr(masks, "free", None) if fixed.size else None
    scale = max(float(problem.scale), 1e-300)
    target = settings.tol_res * scale
    R, _ = evaluate(False)
    R[fixed] = 0.0
    tangents, inc, r0, r_last, best = 0, np.inf, None, np.inf, np.inf
    it = applied = 0  # applied: updates made (= it, unless a callback raised inside an iteration)
    try:
        for it in range(settings.max_iter + 1):
            rn = float(np.linalg.norm(R))
            for callback in _observers:
                callback(it, rn, target)
            if not np.isfinite(rn):
                raise NewtonFailure(f"non-finite residual at iteration {it}")
            if rn <= target and (it == 0 or inc <= settings.tol_inc):
                break
            if rn <= target and settings.estimate_increment and tangents > 0 and _estimate_small(solver, R, free,
                                                                                                 settings.tol_inc):
                break
            if inc <= settings.tol_stall * problem.length and rn <= settings.stall_factor * target:
                break
            r0 = rn if r0 is None else r0
            best = min(best, rn) if it > 0 else best
            if rn > settings.diverge_factor * max(r0, target):
                raise NewtonFailure(f"residual diverged to {rn:.3g} at iteration {it}")
            if settings.stall_after is not None and it >= settings.stall_after and best >= r0:
                raise NewtonFailure(f"no progress in {it} iterations (residual {rn:.3e}, never below the "
                                    f"start's {r0:.3e})")
            if it == settings.max_iter:
                raise NewtonFailure(f"no convergence in {settings.max_iter} iterations (residual {rn:.3e}, "
                                    f"tolerance {target:.3e}, last increment {inc:.3e})")
            _, K = evaluate(True)  # a tangent at the current iterate (its residual is the same R)
            tangents += 1
            if fixed.size and (free is None or sweep is not None):  # (a pass over K: only when needed)
                apply_dirichlet_scaled(K, R.copy(), masks)
            if settings.reuse_factorization and ((tangents > 1 and rn <= settings.reuse_below * r_last)
                                                 or (tangents == 1 and settings.reuse_first)):
                _factorize(solver, K, free, reuse=True)
            else:
                _factorize(solver, K, free)
            du = _solve(solver, -R, free)
            r_last = rn
            if not np.all(np.isfinite(du)):
                raise NewtonFailure(f"linear solve gave non-finite increment at iteration {it}")
            if limit is not None:
                du = limit(du)
            apply_increment(du)
            applied += 1
            R, _ = evaluate(False)
            R[fixed] = 0.0
            if sweep is not None:
                R, du = sweep(K, R, du, settings.rt_sweeps, settings.rt_fresh_first and it == 0)
            inc = float(np.abs(du).max())
    finally:  # failed attempts count too: they cost as much
        counters["iterations"] = counters.get("iterations", 0) + applied
        counters["tangents"] = counters.get("tangents", 0) + tangents
    return it


def limit_rotation(du, rotation_dofs, cap):
    """``du`` scaled so that its largest rotation component ``|du[rotation_dofs]|_inf`` is at most
    ``cap`` (rad): the ``limit`` of the BD steps and the network solves, a trust region on the
    nearly free spin modes."""
    big = float(np.abs(du[rotation_dofs]).max(initial=0.0))
    return du * (cap / big) if big > cap else du


# relative residual of the estimate's solve (CheckedSolver.solve(rtol=...)): the estimate uses the
# last factored tangent, of the iterate before, so it is itself a first-order approximation: one
# float32 solve (residual ~1e-3 at paper scale) suffices, no refinement (docs/benchmarks.md,
# section 6)
ESTIMATE_RTOL = 1e-2


def _estimate_small(solver, R, free, tol_inc):
    """True if the quasi-Newton increment ``K_last^-1 (-R)`` is finite and within ``tol_inc``
    (solved to ``ESTIMATE_RTOL`` where the solver takes a tolerance)."""
    try:
        d = _solve(solver, -R, free, ESTIMATE_RTOL)
    except np.linalg.LinAlgError:
        return False
    return bool(np.all(np.isfinite(d)) and np.abs(d).max(initial=0.0) <= tol_inc)


def _factorize(solver, K, free, reuse=False):
    """Factor K, or its free part ``free.matrix(K)`` (``assembly.FreeDofs``; None: K itself, its
    fixed rows made identity by ``apply_dirichlet_scaled``)."""
    if free is not None and free.n == 0:
        return
    A = K if free is None else free.matrix(K)
    if reuse:
        solver.factorize(A, reuse=True)
    else:
        solver.factorize(A)


def _solve(solver, b, free, rtol=None):
    """The solution of the last factored system for the (ndof,) right-hand side b: zero at the fixed
    DOFs when ``free`` reduces the system; ``rtol`` for a solver that takes one (``CheckedSolver``)."""
    if free is not None:
        if free.n == 0:
            return np.zeros_like(b)
        return free.expand(_solve(solver, free.restrict(b), None, rtol))
    if rtol is not None and isinstance(solver, CheckedSolver):
        return solver.solve(b, rtol=rtol)
    return solver.solve(b)

"""Static equilibrium by load stepping and Newton-Raphson, with step cutting on divergence.

Residual ``R(u; lambda) = f_int(u) - lambda f_ext(u)``, tangent ``K = K_int - lambda dF_ext/du``
(dead loads; a dead moment inside an element has a load stiffness).  The load factor ``lambda``
goes 0 -> 1 in ``steps`` equal increments; a failed increment is halved (state restored) up to
``max_cuts`` times and grows back after each success (``continuation.advance`` on the Python
path, its compiled twin in ``_dense_newton``); results are reported at the nominal steps.
"""
import functools

import numpy as np

from beamfem import continuation
from beamfem.assembly import Assembler, apply_dirichlet_scaled
from beamfem.loads import external_forces
from beamfem.newton import NewtonSettings, newton


class ConvergenceError(RuntimeError):
    """A load step could not be converged even with the smallest allowed increment."""


def default_solver():
    from beamfem.linsolve import make_solver
    return make_solver("auto")


@functools.lru_cache(maxsize=None)
def _default_check_tol():
    """check_tol of ``default_solver()`` (``make_solver``'s default), without building it."""
    import inspect

    from beamfem.linsolve import make_solver
    return inspect.signature(make_solver).parameters["check_tol"].default


class StaticProblem:
    """A model, its dead loads (``PointLoad`` list), fixed DOFs (bool mask) and extra force terms
    (objects with ``dofmaps`` and ``evaluate(tangent)``, e.g. crosslink beams): a
    ``newton.Problem`` at the load factor ``factor``.

    solver: the linear solver, None for ``default_solver()`` built on first use (``solver``)."""
    limit = None  # (newton.Problem: no increment limit, no mixed stresses)
    stresses = None
    # the residual and tangent of ``evaluate`` are those that the compiled dense path
    # (``beamfem._dense_newton``) computes for the model, loads and supports (``solve_static``
    # takes that path where ``compiled_path_reason`` allows): a subclass that changes them sets False
    plain_beam = True

    def __init__(self, model, loads, fixed, solver=None, settings=None, extra=None):
        self.model, self.loads, self.fixed = model, loads, fixed
        self._solver = solver
        self.settings = NewtonSettings() if settings is None else settings
        self.extra = [] if extra is None else extra
        self._assembler = self._masks = None  # built on first use: the compiled path needs neither
        f1, _ = external_forces(self.model, self.loads, 1.0, stiffness=False)
        f1[self.fixed] = 0.0
        self.scale = float(np.linalg.norm(f1)) or 1.0
        self.length = 1.0 + float(np.abs(self.model.node_r[self.model.node_boundary]).max())
        self.factor = 0.0

    @property
    def solver(self):
        """The linear solver (``default_solver()`` unless one was given)."""
        if self._solver is None:
            self._solver = default_solver()
        return self._solver

    @solver.setter
    def solver(self, solver):
        self._solver = solver

    @property
    def given_solver(self):
        """The linear solver if one was given or built, else None (``default_solver()`` to come)."""
        return self._solver

    def state(self):
        return self.model.state()

    def set_state(self, state):
        self.model.set_state(state)

    def apply_increment(self, du):
        self.model.apply_increment(du)

    @property
    def assembler(self):
        """Fixed-pattern CSR assembler of elements, extras and load stiffness blocks."""
        if self._assembler is None:
            maps = [self.model.elements.dofs] + [m for x in self.extra for m in x.dofmaps]
            self._assembler = Assembler(self.model.ndof, maps + self._load_dofmaps())
        return self._assembler

    @property
    def masks(self):
        """Dirichlet masks of ``fixed`` for ``assembler`` (``Assembler.dirichlet_masks``)."""
        if self._masks is None:
            self._masks = self.assembler.dirichlet_masks(self.fixed)
        return self._masks

    def _load_dofmaps(self):
        _, stiff = external_forces(self.model, self.loads, 1.0)
        return [np.array([d for d, _ in stiff])] if stiff else []

    def internal(self, tangent=True):
        """Global internal force vector and (optionally) the element tangent blocks."""
        res, kt = self.model.evaluate(tangent)
        vecs, blocks = [res], [kt]
        for x in self.extra:
            xv, xb = x.evaluate(tangent)
            vecs += xv
            blocks += xb if tangent else []
        f = self.assembler.vector(vecs)
        return f, (blocks if tangent else None)

    def evaluate(self, tangent=True):
        """R and (if asked) K at the current state and load factor."""
        fi, blocks = self.internal(tangent)
        fe, stiff = external_forces(self.model, self.loads, self.factor)
        if not tangent:
            return fi - fe, None
        blocks = blocks + ([-np.array([k for _, k in stiff])] if stiff else [])
        return fi - fe, self.assembler.matrix(blocks)

    def reactions(self):
        """Support reactions (ndof,): R at fixed DOFs (f_int - f_ext), zero elsewhere; pN, pN um."""
        fi, _ = self.internal(False)
        fe, _ = external_forces(self.model, self.loads, self.factor)
        out = np.zeros(self.model.ndof)
        out[self.fixed] = (fi - fe)[self.fixed]
        return out

    def solve_at(self, factor):
        """Newton at load factor ``factor`` from the current state; returns iterations."""
        self.factor = factor
        return newton(self, self.settings)

    def sweep_dofs(self):
        """Free position and tangent DOFs (sorted), the unknowns of ``sweep``."""
        m = self.model
        rt = np.zeros(m.ndof, bool)
        for i in np.nonzero(m.node_boundary)[0]:
            rt[m.node_field_dofs(i, "r")] = True
            rt[m.node_field_dofs(i, "t")] = True
        return np.nonzero(rt & ~np.asarray(self.fixed, bool))[0]

    def sweep(self, K, R, du, n, fresh=False):
        """Position/tangent sweeps after a Newton update (``beamfem.newton`` module docstring).

        K: the iteration's tangent (CSR, Dirichlet applied); R: residual at the updated state
        (fixed DOFs zeroed); du: the Newton increment; fresh: use the tangent at the updated
        state instead of K.  Up to n times: solve ``K_ss d = -R_s`` on
        the free (r, t) DOFs s and add d; keep it only if ||R|| drops, stop when it drops by less
        than half.  Returns (R, total increment du + sum d).
        """
        from scipy.linalg import lu_factor, lu_solve
        from scipy.sparse.linalg import splu

        from beamfem.linsolve import SMALL_N
        if getattr(self, "_sweep_sel", None) is None:
            self._sweep_sel = self.sweep_dofs()
        sel = self._sweep_sel
        if sel.size == 0:
            return R, du
        if fresh:
            _, K = self.evaluate(True)
            apply_dirichlet_scaled(K, R.copy(), self.masks)
        Kss = K[sel][:, sel]
        if sel.size < SMALL_N:
            lu = lu_factor(Kss.toarray(), check_finite=False)
            solve = lambda b: lu_solve(lu, b, check_finite=False)  # noqa: E731
        else:
            solve = splu(Kss.tocsc()).solve
        return self._sweep_increments(solve, R, du, sel, n)

    def _sweep_increments(self, solve, R, du, sel, n):
        """Up to ``n`` solves ``d = solve(-R[sel])`` after a Newton update, each kept only while
        ||R|| drops, stopping when it drops by less than half; ``solve`` may raise ``LinAlgError``
        (the sweeps stop).  Returns (R, du + sum of the kept d)."""
        model, fixed = self.model, self.masks[2]
        rn = float(np.linalg.norm(R))
        total = du.copy()
        step = np.zeros(model.ndof)
        for _ in range(n):
            try:
                d = solve(-R[sel])
            except np.linalg.LinAlgError:
                break
            if not np.all(np.isfinite(d)):
                break
            saved = model.state()
            step[sel] = d
            model.apply_increment(step)
            R2, _ = self.evaluate(False)
            R2[fixed] = 0.0
            n2 = float(np.linalg.norm(R2))
            if not n2 < rn:  # no gain (or non-finite): keep the Newton iterate
                model.set_state(saved)
                break
            total[sel] += d
            R, stop, rn = R2, n2 > 0.5 * rn, n2
            if stop:
                break
        return R, total


def compiled_path_reason(problem):
    """Why ``problem`` cannot take the compiled dense path (``beamfem._dense_newton``), or None.

    The compiled path covers: a problem that declares itself a plain beam problem
    (``plain_beam``: ``StaticProblem``'s residual and tangent) on a ``BeamModel`` (HSR elements
    only), dead ``PointLoad`` forces/moments, Dirichlet supports, no ``extra`` force terms,
    fewer than ``linsolve.SMALL_N`` DOFs (where the linear solver is a dense LU anyway), Newton
    without ``estimate_increment``, a non-symmetric solver whose chain starts with the dense LU
    ("auto" or "dense").
    """
    from beamfem.linsolve import SMALL_N, CheckedSolver
    from beamfem.loads import PointLoad
    from beamfem.model import BeamModel
    if not getattr(problem, "plain_beam", False):
        return f"{type(problem).__name__} is not a plain beam problem"
    model, solver = problem.model, problem.given_solver
    if not isinstance(model, BeamModel):
        return f"model {type(model).__name__} is not a BeamModel"
    if problem.extra:
        return "extra force terms (e.g. crosslinks)"
    if model.ndof >= SMALL_N:
        return f"{model.ndof} DOFs >= {SMALL_N}"
    if not all(type(ld) is PointLoad for ld in problem.loads):
        return "loads other than PointLoad"
    if problem.settings.estimate_increment:
        return "Newton with estimate_increment"
    if solver is None:  # the default, not built yet: make_solver("auto"), a dense LU below SMALL_N
        return None
    if not isinstance(solver, CheckedSolver) or solver.symmetric:
        return "linear solver is not a non-symmetric CheckedSolver"
    chain = solver.small_chain if solver.small_chain is not None else solver.chain
    if chain[0] != "dense":
        return f"linear solver chain {chain} does not start with the dense LU"
    return None


def _compiled_arrays(problem, compiled):
    if compiled is False or compiled == "never":
        return None
    if compiled not in (True, "auto"):
        raise ValueError(f"compiled must be 'auto', True or False, got {compiled!r}")
    why = compiled_path_reason(problem)
    if why is not None:
        if compiled is True:
            raise ValueError(f"compiled path requested but not applicable: {why}")
        return None
    from beamfem._dense_newton import DenseArrays
    solver = problem.given_solver
    return DenseArrays(problem, _default_check_tol() if solver is None else solver.check_tol)


def solve_static(problem, steps=10, max_cuts=10, on_step=None, compiled="auto"):
    """Ramp the load factor to 1 in ``steps`` equal steps; ``on_step(k, factor, iterations)`` after each.

    Each Newton solve starts from the last converged state.
    compiled: "auto" runs each load step (Newton iterations and cuts) in one numba call
    (``beamfem._dense_newton``: same equations, same tests, dense storage) when
    ``compiled_path_reason`` finds nothing against it; True requires it; False never uses it.
    If its dense solve fails the backward-error check the step is redone here in Python.
    Returns a list of dicts ``{load_factor, iterations, substeps}``.
    """
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    dense = _compiled_arrays(problem, compiled)
    nominal = 1.0 / steps
    out = []
    lam = 0.0
    batch = _compiled_all_steps(problem, dense, steps, max_cuts) if dense is not None and on_step is None else None
    for k in range(1, steps + 1):
        target = k * nominal if k < steps else 1.0
        iters, sub = 0, 0
        if batch is not None:  # all steps already ran in one compiled call: read step k's record
            lam, iters, sub, ok = _compiled_record(problem, batch[k - 1], k, steps, target, max_cuts)
            if not ok:
                batch = dense = None
        elif dense is not None:
            lam, iters, sub, ok = _compiled_step(problem, dense, k, steps, lam, target, nominal, max_cuts)
            if not ok:  # a dense solve failed its check: this and later steps in Python
                dense = None
        if lam < target - 1e-14:
            lam, it_py, sub_py = _python_step(problem, k, steps, lam, target, nominal, max_cuts)
            iters, sub = iters + it_py, sub + sub_py
        out.append({"load_factor": target, "iterations": iters, "substeps": sub})
        if on_step is not None:
            on_step(k, target, iters)
    return out


def _compiled_all_steps(problem, dense, steps, max_cuts):
    """All nominal steps in one ``_dense_newton.steps_dense`` call (no ``on_step`` to call in
    between): its info rows, or None (state restored) if an exactly singular dense matrix raised,
    and then the steps run one call at a time."""
    saved = problem.model.state()
    try:
        return dense.steps(problem.model, steps, max_cuts)
    except np.linalg.LinAlgError:
        problem.model.set_state(saved)
        return None


def _compiled_step(problem, dense, k, steps, lam, target, nominal, max_cuts):
    """One nominal step in ``_dense_newton.step_dense``: (lambda, iterations, substeps, ok)."""
    model = problem.model
    saved = model.state()
    try:
        info = dense.step(model, lam, target, nominal, max_cuts)
    except np.linalg.LinAlgError:  # exactly singular dense matrix: let the Python path decide
        model.set_state(saved)
        return lam, 0, 0, False
    return _compiled_record(problem, info, k, steps, target, max_cuts)


def _compiled_record(problem, info, k, steps, target, max_cuts):
    """(lambda, iterations, substeps, ok) from a ``step_dense`` info; raises ConvergenceError
    for STEP_FAILED."""
    from beamfem import _dense_newton as dn
    status, lam_new = int(info[0]), float(info[1])
    if status == dn.STEP_FAILED:
        problem.factor = float(info[5])
        raise ConvergenceError(
            f"load step {k} of {steps} (load factor {lam_new:.6g} -> {target:.6g}) did not "
            f"converge after {max_cuts} step cuts: {dn.failure_message(info, problem.settings.max_iter)}")
    problem.factor = lam_new
    return lam_new, int(info[2]), int(info[3]), status == dn.CONVERGED


def _python_step(problem, k, steps, lam, target, nominal, max_cuts):
    """One nominal step with ``newton.newton`` under ``continuation.advance`` (halving up to
    ``max_cuts`` times, doubling back up to ``nominal``): (lambda, iterations, substeps)."""
    def give_up(trial, err):
        raise ConvergenceError(
            f"load step {k} of {steps} (load factor {trial.start:.6g} -> {target:.6g}) did not "
            f"converge after {max_cuts} step cuts: {err}") from None
    model = problem.model
    r = continuation.advance(lambda trial: problem.solve_at(trial.value), lam, target,
                             continuation.Steps(nominal, max_cuts=max_cuts, max_step=nominal),
                             model.state, model.set_state, until=target - 1e-14, last_resort=give_up)
    return r.value, r.iterations, r.steps

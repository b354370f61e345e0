"""One pull experiment level by level (``run_pull``): static load continuation through the levels
with step cuts and the pseudo-time relaxation as the last resort, or the dynamic ramp; every level
recorded (``pull_record.Recorder``), checked (``finish_checks``) and checkpointed."""
import time as _time
from pathlib import Path

import numpy as np

from beamfem import continuation
from beamfem.newton import NewtonFailure
from beamfem.static import ConvergenceError  # the CLI maps it to exit code 1
from pipelines import finish_checks, pull_record
from pipelines.checkpoint import resume_point
from pipelines.assemble import Progress
from pipelines.pull_record import Recorder
from pipelines.pull_setup import frame
from pipelines.scene import experiment


class PullError(ConvergenceError):
    """A load level could not be converged."""


FOLD_LIMIT = 2.8  # rad: an iterate this close to the pi limit of the triad interpolation
FOLD_CUTS = 3  # step cuts at a level before folded iterates send the pull to refinement


def _static_levels(setup, mech, f_unit, rec, bar, label="", warm=(), start=0):
    """Load continuation through the recorded levels from level ``start`` (the model at level
    ``start - 1``'s equilibrium); ``warm[k]``: a guess of level k's state."""
    mech.watch_rotations = True
    levels = setup.p["levels"]
    F_prev = levels[start - 1] if start else 0.0
    for k, F in enumerate(levels[start:], start):
        mech.worst_rotation = np.zeros(0)  # per level: the failing level's iterates decide
        iters = _reach_level(setup, mech, f_unit, F_prev, F, label, warm[k] if k < len(warm) else None)
        F_prev = F
        rec.record(F, iters)
        bar.update(k + 1, 0, F=f"{F:g}pN", newton=iters)


def _warm_level(setup, mech, f_unit, F, guess):
    """Newton iterations of a solve at force F started from ``guess``, or None if it fails."""
    p, saved, worst = setup.p, setup.model.state(), mech.worst_rotation
    setup.model.set_state(setup.constrained(guess))
    mech.external = F * f_unit
    try:
        return mech.newton_static(p["regularization_time"], F, p["tol_res"], p["max_iter"])
    except NewtonFailure:  # the guess was on another branch: as if it had not been tried
        setup.model.set_state(saved)
        mech.worst_rotation = worst
        return None


def _fold_check(mech):
    """A relaxation callback ending it (NewtonFailure) once an iterate folds an element beyond
    ``FOLD_LIMIT``: loosely solved steps would otherwise relax on through folds that the elements
    cannot represent, where the refinement round is the way out."""
    def check(step, dt, rn):
        if mech.worst_rotation.max(initial=0.0) > FOLD_LIMIT:
            raise NewtonFailure(f"relaxation step {step}: an element folds to |Psi| = "
                                f"{mech.worst_rotation.max():.3f} rad")
    return check


def _reach_level(setup, mech, f_unit, F_prev, F, label, guess=None):
    """Continue from the equilibrium at F_prev to F (pN); Newton iterations used.

    ``continuation.advance`` in force steps from F - F_prev, halved on failure down to
    (F - F_prev) / 2^min(max_cuts, relax_after_cuts), doubled back after each converged step, a
    last step of up to 1.5 steps taken whole; the pull's hooks (``_LevelHooks``): the guess, the
    fold check and the relaxation as the last resort.

    ``guess``: a state near an equilibrium at F (a coarser discretization's), tried once when the
    first continuation step fails: continuation comes first because it follows the path (the
    guess may lie on another branch), the guess then saves the cuts and the relaxation of a limit
    point that the coarse pull has already passed."""
    p = setup.p
    # a level that still fails after a few halvings is usually past a limit point (snap-through),
    # where smaller load steps cannot help but the pseudo-time relaxation can
    steps = continuation.Steps(F - F_prev, min_step=(F - F_prev) / 2 ** min(p["max_cuts"], p["relax_after_cuts"]),
                               max_step=F - F_prev, snap=1.5)
    hooks = _LevelHooks(setup, mech, f_unit, F, label, guess)
    return continuation.advance(hooks.attempt, F_prev, F, steps, setup.model.state, setup.model.set_state,
                                until=F * (1 - 1e-14), on_failure=hooks.on_failure,
                                last_resort=hooks.relax).iterations


class _LevelHooks:
    """What ``_reach_level`` adds to ``continuation.advance`` at level F (pN): the Newton solve
    of a trial force (a failed mixed solve redone ordinary per ``redo_ordinary``), the guess
    tried once after the first failure, the fold check (``FOLD_LIMIT``, ``FOLD_CUTS``) and the
    pseudo-time relaxation as the last resort, with the pull's error messages."""

    def __init__(self, setup, mech, f_unit, F, label, guess):
        self.setup, self.mech, self.f_unit, self.F, self.label, self.guess = setup, mech, f_unit, F, label, guess
        self.p = setup.p

    def attempt(self, trial):
        p = self.p
        self.mech.external = trial.value * self.f_unit
        redo = p["redo_ordinary"] == "always" or (p["redo_ordinary"] == "first" and trial.cuts == 0)
        return self.mech.newton_static(p["regularization_time"], trial.value, p["tol_res"], p["max_iter"],
                                       redo_ordinary=redo, stall_after=p["stall_after"])

    def folded(self):
        return self.mech.worst_rotation.max(initial=0.0) > FOLD_LIMIT

    def on_failure(self, trial, err):
        """The guess (its iterations if it converges: the level reached), then the fold check:
        after ``FOLD_CUTS`` failures with folded iterates, refinement (``fold_error``)."""
        if self.guess is not None:
            got = _warm_level(self.setup, self.mech, self.f_unit, self.F, self.guess)
            self.guess = None
            if got is not None:
                return got
            self.mech.external = trial.value * self.f_unit
        if self.folded() and trial.cuts + 1 >= FOLD_CUTS:
            self.fold_error(trial, err)
        return None

    def fold_error(self, trial, err):
        """Neither smaller steps nor relaxation can help: refine."""
        raise PullError(f"{self.label}force level {self.F:g} pN: no equilibrium at {trial.value:.6g} pN: Newton "
                        f"iterates fold an element to |Psi| = {self.mech.worst_rotation.max():.3f} rad "
                        f"(limit pi) ({err})") from None

    def relax(self, trial, err):
        """The last resort: pseudo-time relaxation at ``trial.value``; its Newton iterations."""
        if self.folded():
            self.fold_error(trial, err)
        p, mech = self.p, self.mech
        try:
            return mech.relax(trial.value, p["tol_res"], dt0=p["dt"], h_newton=p["regularization_time"],
                              max_iter=p["max_iter"], max_steps=p["relax_steps"],
                              step_max_iter=p["relax_step_max_iter"], step_rtol=p["relax_step_rtol"],
                              on_step=None if p["relax_step_rtol"] is None else _fold_check(mech))["iterations"]
        except NewtonFailure as err2:
            raise PullError(f"{self.label}force level {self.F:g} pN: no equilibrium at {trial.value:.6g} pN "
                            f"(Newton: {err}; relaxation: {err2})") from None


def _dynamic_levels(setup, mech, f_unit, rec, bar, label="", start=0):
    """The viscous ramp, from level ``start`` (the model in level ``start - 1``'s state)."""
    p = setup.p
    levels = np.array(p["levels"])
    T, Fmax = p["ramp_time"], levels[-1]
    t_levels = levels / Fmax * T
    grid = np.union1d(np.arange(1, int(np.ceil(T / p["dt"] - 1e-9)) + 1) * p["dt"], t_levels)
    grid = grid[grid <= T * (1 + 1e-12)]
    # a level time and a step time apart by round-off are one point (else a step of ~1e-17 s)
    grid = grid[np.concatenate([[True], np.diff(grid) > 1e-12 * T])]
    t, k, iters = 0.0, start, 0
    if start:  # the first grid time at which level start - 1 was recorded
        t = float(grid[np.nonzero(np.abs(t_levels[start - 1] - grid) <= 1e-12 * T)[0][0]])
        grid = grid[grid > t]
    fresh = True  # the next step factors afresh: the ramp may resume here (pull_record.LevelCheckpoint)
    for t_next in grid:
        iters += _ramp_interval(setup, mech, f_unit, (Fmax, T), t, t_next, label, reuse_first=not fresh)
        t, fresh = t_next, False
        while k < len(levels) and abs(t_levels[k] - t) <= 1e-12 * T:
            rec.record(float(levels[k]), iters)
            bar.update(k + 1, 0, F=f"{levels[k]:g}pN", newton=iters)
            iters = 0
            k += 1
            fresh = fresh or resume_point(k, p["checkpoint_every"])


def _ramp_interval(setup, mech, f_unit, ramp, t, t_next, label, reuse_first=False):
    """Implicit Euler from t to t_next (s) at the ramp force F(t) = F_max t / T, the step halved on
    failure up to ``max_cuts`` times in all (``continuation.advance``); Newton iterations.
    ``ramp``: (F_max (pN), T (s)); ``reuse_first``: each step's first tangent on the last solve's
    factors."""
    p = setup.p
    Fmax, T = ramp

    def attempt(trial):
        Fs = Fmax * trial.value / T
        mech.external = Fs * f_unit
        return mech.step(trial.step, max(Fs, 0.5), max(p["ramp_tol_res"], 1e-9), p["max_iter"], tol_inc=p["ramp_tol_inc"],
                         reuse_first=reuse_first)

    def give_up(trial, err):
        raise PullError(f"{label}dynamic ramp: step at t = {trial.start:.6g} s failed after {p['max_cuts']} "
                        f"halvings: {err}") from None
    steps = continuation.Steps(t_next - t, max_cuts=p["max_cuts"], grow=1.0, snap=None)
    return continuation.advance(attempt, t, t_next, steps, setup.model.state, setup.model.set_state,
                                until=t_next - 1e-15, last_resort=give_up).iterations


def _flush(checkpoint, rec):
    if checkpoint is not None:
        checkpoint.flush(rec)


def run_pull(setup, direction, out_path, realization=0, progress=True, refinement=None, warm=(), resume=None,
             checkpoint=None):
    """One pull experiment from the equilibrated state held by ``setup``; writes ``out_path``.

    ``warm``: states (``BeamModel.state()``) near the equilibria of the first levels (a refinement
    rerun's mapped solutions), tried where direct continuation fails.  A ``PullError`` carries the
    states of the levels that were reached (``err.states``).  ``resume``: a
    ``pull_record.ResumePoint`` to continue from; ``checkpoint``: called after every level
    (``pull_record.LevelCheckpoint``).
    """
    token = direction
    direction, at = experiment(token)
    if at != setup.at:
        raise ValueError(f"experiment {token!r} run on a set-up for load point {setup.at!r}")
    net, m, p = setup.net, setup.model, setup.p
    m.set_state(setup.reference_state)
    mech = setup.mechanics()
    v, f_unit = setup.unit_force_vector(direction)
    rec = Recorder(setup, mech)
    label = f"{Path(out_path).parent.name}/{Path(out_path).name}: "
    rec.check = finish_checks.PullChecks(setup, mech, v, label, None if checkpoint is None else checkpoint.path.name)
    start = pull_record.restore(rec, resume) if resume is not None else 0
    rec.checkpoint = checkpoint
    bar = Progress(len(p["levels"]), f"pull {token}", progress)
    t0, c0 = _time.perf_counter(), _time.process_time()
    bar.step = start
    try:
        with bar.watching_newton():
            if p["mode"] == "dynamic":
                _dynamic_levels(setup, mech, f_unit, rec, bar, label, start)
            else:
                _static_levels(setup, mech, f_unit, rec, bar, label, warm, start)
    except PullError as err:
        err.states = rec.states
        _flush(checkpoint, rec)
        raise
    except KeyboardInterrupt:  # SIGINT, SIGTERM (cli.errors.Terminated): keep every level reached
        _flush(checkpoint, rec)
        raise
    finally:
        setup.last_worst_rotation = mech.worst_rotation
    t_, n1, n2 = frame(setup.tangent)
    attrs = {"realization": realization, "direction": direction, "experiment": token, "load_filament": setup.filament,
             "load_s": setup.s, "load_element": setup.element, "load_xi": setup.xi, "force_direction": v,
             "tangent": t_, "normal1": n1, "normal2": n2, "mode": p["mode"], "shell_um": p["shell"],
             "shell_frame": p["shell_frame"], "pin": p["pin"], "n_pinned_nodes": len(setup.pinned),
             "n_cluster_filaments": int(setup.in_cluster.sum()), "tol_res": p["tol_res"],
             "ramp_tol_res": p["ramp_tol_res"], "ramp_tol_inc": p["ramp_tol_inc"],
             "wall_time_s": _time.perf_counter() - t0,
             "wall_time_total_s": _time.perf_counter() - (refinement or {}).get("t0", t0),
             "refinement_rounds": (refinement or {}).get("rounds", 0), "prerefine": p["prerefine"],
             "refine_near_um": np.array(p["refine_near"], float),
             "cpu_time_total_s": _time.process_time() - (refinement or {}).get("c0", c0),
             "refined_filaments": np.array((refinement or {}).get("filaments", []), np.int64),
             "attribute_units": "load_s: um; force_direction, tangent, normal1, normal2: 1; shell_um: um; "
                                "wall_time_s, wall_time_total_s, cpu_time_total_s: s; refine_near_um: um; tol_res, ramp_tol_res: relative to the force; ramp_tol_inc: um, rad"}
    rec.check(rec.rows)
    finish_checks.finite_state(m, label)
    if p["mode"] == "dynamic":
        attrs["ramp_time_s"] = p["ramp_time"]
        net.time += p["ramp_time"]
    path = net.save(out_path, "pull", attrs, rec.groups())
    if p["mode"] == "dynamic":
        net.time -= p["ramp_time"]
    return path

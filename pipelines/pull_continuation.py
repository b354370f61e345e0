"""One pull experiment level by level (``run_pull``): static load continuation through the levels
with step cuts and the pseudo-time relaxation as the last resort, or the dynamic ramp; every level
recorded (``pull_record.Recorder``), checked (``finish_checks``) and checkpointed."""
import time as _time
from pathlib import Path

import numpy as np

from beamfem.newton import NewtonFailure
from beamfem.static import ConvergenceError  # the CLI maps it to exit code 1
from pipelines import finish_checks, pull_record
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

    ``guess``: a state near an equilibrium at F (a coarser discretization's), tried once when the
    first continuation step fails: continuation comes first because it follows the path (the
    guess may lie on another branch), the guess then saves the cuts and the relaxation of a limit
    point that the coarse pull has already passed."""
    p = setup.p
    tol, h = p["tol_res"], p["regularization_time"]
    cur, sub, iters, cuts = F_prev, F - F_prev, 0, 0
    # a level that still fails after a few halvings is usually past a limit point (snap-through),
    # where smaller load steps cannot help but the pseudo-time relaxation can
    min_sub = (F - F_prev) / 2 ** min(p["max_cuts"], p["relax_after_cuts"])
    while cur < F * (1 - 1e-14):
        trial = min(cur + sub, F) if cur + 1.5 * sub < F else F
        mech.external = trial * f_unit
        saved = setup.model.state()
        try:
            redo = p["redo_ordinary"] == "always" or (p["redo_ordinary"] == "first" and cuts == 0)
            iters += mech.newton_static(h, trial, tol, p["max_iter"], redo_ordinary=redo)
        except NewtonFailure as err:
            setup.model.set_state(saved)
            if guess is not None:
                got = _warm_level(setup, mech, f_unit, F, guess)
                guess = None
                if got is not None:
                    return iters + got
                mech.external = trial * f_unit
            cuts += 1
            folded = mech.worst_rotation.max(initial=0.0) > FOLD_LIMIT
            if sub > min_sub and not (folded and cuts >= FOLD_CUTS):
                sub *= 0.5
                continue
            if folded:  # neither smaller steps nor relaxation can help: refine
                raise PullError(f"{label}force level {F:g} pN: no equilibrium at {trial:.6g} pN: Newton "
                                f"iterates fold an element to |Psi| = {mech.worst_rotation.max():.3f} rad "
                                f"(limit pi) ({err})") from None
            try:
                iters += mech.relax(trial, tol, dt0=p["dt"], h_newton=h, max_iter=p["max_iter"],
                                    max_steps=p["relax_steps"], step_max_iter=p["relax_step_max_iter"],
                                    step_rtol=p["relax_step_rtol"],
                                    on_step=None if p["relax_step_rtol"] is None else _fold_check(mech))["iterations"]
            except NewtonFailure as err2:
                raise PullError(f"{label}force level {F:g} pN: no equilibrium at {trial:.6g} pN "
                                f"(Newton: {err}; relaxation: {err2})") from None
        cur = trial
        sub = min(2 * sub, F - F_prev)
    return iters


def _dynamic_levels(setup, mech, f_unit, rec, bar, label="", start=0):
    """The viscous ramp, from level ``start`` (the model in level ``start - 1``'s state)."""
    p = setup.p
    levels = np.array(p["levels"])
    T, Fmax = p["ramp_time"], levels[-1]
    t_levels = levels / Fmax * T
    grid = np.union1d(np.arange(1, int(np.ceil(T / p["dt"] - 1e-9)) + 1) * p["dt"], t_levels)
    grid = grid[grid <= T * (1 + 1e-12)]
    t, k, iters = 0.0, start, 0
    if start:  # the first grid time at which level start - 1 was recorded
        t = float(grid[np.nonzero(np.abs(t_levels[start - 1] - grid) <= 1e-12 * T)[0][0]])
        grid = grid[grid > t]
    for t_next in grid:
        done, h, level = t, t_next - t, 0
        while done < t_next - 1e-15:
            step = min(h, t_next - done)
            Fs = Fmax * (done + step) / T
            mech.external = Fs * f_unit
            saved = setup.model.state()
            try:
                iters += mech.step(step, max(Fs, 0.5), max(p["tol_res"], 1e-9), p["max_iter"])
            except NewtonFailure as err:
                setup.model.set_state(saved)
                level += 1
                if level > p["max_cuts"]:
                    raise PullError(f"{label}dynamic ramp: step at t = {done:.6g} s failed after {p['max_cuts']} halvings: {err}") from None
                h *= 0.5
                continue
            done += step
        t = t_next
        while k < len(levels) and abs(t_levels[k] - t) <= 1e-12 * T:
            rec.record(float(levels[k]), iters)
            bar.update(k + 1, 0, F=f"{levels[k]:g}pN", newton=iters)
            iters = 0
            k += 1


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
        raise
    finally:
        setup.last_worst_rotation = mech.worst_rotation
    t_, n1, n2 = frame(setup.tangent)
    attrs = {"realization": realization, "direction": direction, "experiment": token, "load_filament": setup.filament,
             "load_s": setup.s, "load_element": setup.element, "load_xi": setup.xi, "force_direction": v,
             "tangent": t_, "normal1": n1, "normal2": n2, "mode": p["mode"], "shell_um": p["shell"],
             "shell_frame": p["shell_frame"], "pin": p["pin"], "n_pinned_nodes": len(setup.pinned),
             "n_cluster_filaments": int(setup.in_cluster.sum()), "tol_res": p["tol_res"],
             "wall_time_s": _time.perf_counter() - t0,
             "wall_time_total_s": _time.perf_counter() - (refinement or {}).get("t0", t0),
             "refinement_rounds": (refinement or {}).get("rounds", 0), "prerefine": p["prerefine"],
             "refine_near_um": np.array(p["refine_near"], float),
             "cpu_time_total_s": _time.process_time() - (refinement or {}).get("c0", c0),
             "refined_filaments": np.array((refinement or {}).get("filaments", []), np.int64),
             "attribute_units": "load_s: um; force_direction, tangent, normal1, normal2: 1; shell_um: um; "
                                "wall_time_s, wall_time_total_s, cpu_time_total_s: s; refine_near_um: um; tol_res: relative to the force"}
    rec.check(rec.rows)
    finish_checks.finite_state(m, label)
    if p["mode"] == "dynamic":
        attrs["ramp_time_s"] = p["ramp_time"]
        net.time += p["ramp_time"]
    path = net.save(out_path, "pull", attrs, rec.groups())
    if p["mode"] == "dynamic":
        net.time -= p["ramp_time"]
    return path

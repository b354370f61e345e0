"""Stage 2, ``netforce equilibrate``: the assembled network relaxes to mechanical equilibrium.

Temperature and the binding/unbinding rates are off (paper :286-288): no noise, no linker moves,
the crosslink set is frozen.  Two methods (config section ``equilibrate``, its solver tuning under
``numerics.equilibrate``; every key in ``docs/config.md``)::

    equilibrate: {method: static, time: 1.0, dt: 0.01, refine: 0}
    numerics:
      equilibrate: {tol: 1.0e-8, growth: 4.0, max_steps: 400, max_halvings: 12, max_iter: 25,
                    regularization_time: 1.0e4, refine_at: start, step_max_iter: 8}

* ``damped`` -- the paper's protocol: ``time`` (1 s) of implicit Euler dynamics with the filament
  drag on the grid of step ``dt``, each sub-step solved to ``tol`` (absolute).  A sub-step that
  Newton does not converge in ``step_max_iter`` iterations is halved at once; the sub-step is kept
  from one grid step to the next and doubled again after ``numerics.equilibrate.restore_after``
  (1) converged sub-steps that end on a multiple of the doubled sub-step, so the sub-steps land on
  the grid.  The first sub-step is ``dt / 2^start_halvings`` (9: ~2e-5 s), halved further if it
  fails.  (The assembled network's first steps need ~1e-5 s: starting at ``dt``, the first grid
  step pays 7-9 failed attempts, each one through the whole solver chain; restarting every grid
  step at ``dt`` would pay them again at each of them.)  The static residual reached is stored; it is
  generally *not* below ``tol`` (the slowest network modes relax over seconds).
* ``static`` (default) -- a direct static equilibrium solve: pseudo-time relaxation with a growing
  step (from ``dt / 2^start_halvings``, times ``growth`` after every converged step, up to
  ``regularization_time``), then a
  regularized Newton solve (iteration matrix ``K + C/regularization_time``, unregularized static
  residual; ``pipelines/mechanics.py``), until the static residual is below ``tol``.  Each
  pseudo-time step is solved to ``mechanics.STEP_RTOL`` of the static residual at its start (the
  path needs no more; the end state is converged to ``tol``).  This is the default because it is
  the one that reaches a true equilibrium.

``refine`` (n): every element of every filament is halved n times before the relaxation
(``pipelines/network/refine.py``: centreline exact, triads interpolated, crosslinks and spots
kept), so the equilibrated network, and every pull from it, has 2^n times the assembly's
elements.  The assembly's 1 um elements are longer than the mean segment between crosslinks
(0.55 um): under load they fold and produce spurious limit points, which slow the pulls and
shift their answers; the low-force compliance is within 3.6 % of its extrapolated limit at
``refine: 2`` (docs/benchmarks.md, section 10).

``refine_at``: ``start`` (default) refines the assembled (thermal) state and relaxes the refined
network; ``end`` relaxes at the assembly's discretization first and then, once per halving,
refines and finds the nearest equilibrium (``refined_equilibrium``: a few regularized Newton
iterations from the refined equilibrium, relaxation only if they fail; static method only).
Both reach the same equilibrium; ``end`` is not the default because its re-equilibrations after
each halving fall back to relaxation (CPU times: docs/benchmarks.md, section 10).

``step_max_iter`` (default 8; null: ``max_iter``): Newton iterations allowed in one implicit
Euler step (a pseudo-time step of the static method, a sub-step of the damped one) before the
step is halved (the static method's final regularized Newton solve keeps ``max_iter``): a step
that needs more is too long, and failing it early is cheaper.
``iterations`` counts the converged solves, ``iterations_attempted`` all.

``tol`` is absolute: the 2-norm of the static residual over all DOFs, pN (forces) and pN um
(moments and tangent-work conjugates).  Output ``equilibrated.h5`` (layout in ``docs/hdf5.md``):
the ``Network.save`` groups plus root attributes ``method``, ``residual_norm``, ``max_residual``,
``converged``, ``iterations``, ``steps``, ``relaxation_time_s``, ``elastic_energy_aJ``,
``assembled_elastic_energy_aJ``.  ``time_s`` is the assembly time plus the damped relaxation time
(the static method adds no physical time).

Resume: both methods write ``equilibrating.h5`` (stage ``equilibrate-partial``,
``PartialCheckpoint``: the state the next step starts from, ``filaments/node_position``,
``node_tangent``, ``node_quaternion``, and the step count and statistics; the static method adds
what its relaxation carries to the next attempt, ``mechanics.RelaxState``, as ``relax_dt``,
``relax_fails``, ``relax_hold``, ``relax_residual``) at most every ``checkpoint.interval_s()``
seconds of wall time (60 s; a paper-scale partial is written in tens of milliseconds,
``docs/robustness.md``), the damped method only after a multiple of ``equilibrate.checkpoint_every``
steps; a killed run redoes the deterministic start (load, refinement) and continues after that
step, with the same result as an uninterrupted run (each step starts from the state alone; a damped
step starts on the last step's factors, except the steps a resume may start, which factor afresh:
``checkpoint.resume_point``).  A partial of another start (another assembled state or ``equilibrate``
section, the method included: ``source_digest``) is ignored.  A finished equilibration removes it.
With ``refine_at: end`` only the relaxation at the assembly's discretization is checkpointed.
"""
import hashlib
import math
import sys
import time as _time
from pathlib import Path

import numpy as np

from beamfem import continuation
from beamfem.newton import NewtonFailure
from beamfem.static import ConvergenceError  # the CLI maps it to exit code 1
from pipelines import checkpoint, finish_checks
from pipelines.assemble import OUTPUT as ASSEMBLED, Progress
from pipelines.config import ConfigError, loads_yaml
from pipelines.mechanics import Mechanics, RelaxState
from pipelines.network.refine import refined, with_crosslink_nodes
from pipelines.network.state import Network
from pipelines.scene import parse_scene, stage_overrides

OUTPUT = "equilibrated.h5"
PARTIAL = "equilibrating.h5"
PARTIAL_STAGE = "equilibrate-partial"


class EquilibrationError(ConvergenceError):
    """The relaxation could not be converged."""


def scene_of(path, override=None):
    """The scene stored in a checkpoint (``config_yaml``), with stage sections of ``override`` (and its
    ``numerics`` subsections) on top.  A ``protocol`` in ``override`` replaces the stored one and
    the stored ``equilibrate.method`` and ``pull.mode`` it sets (the override's own sections
    still win)."""
    attrs, _ = checkpoint.read(path)
    cfg = loads_yaml(attrs["config_yaml"])
    override = stage_overrides(override)
    if override and override.get("protocol") is not None:
        cfg["protocol"] = override["protocol"]
        for k, field in (("equilibrate", "method"), ("pull", "mode")):
            cfg[k] = {f: v for f, v in (cfg.get(k) or {}).items() if f != field}
    for k in ("equilibrate", "pull", "campaign"):
        if override and k in override:
            cfg[k] = {**(cfg.get(k) or {}), **(override[k] or {})}
    return parse_scene(cfg)


def load_network(path, stage, override=None):
    scene = scene_of(path, override)
    net, attrs, groups = Network.load(path, scene, stage)
    return net, attrs, groups


def equilibrate(run_dir, config=None, method=None, progress=True, solver=None, force=False):
    """Equilibrate ``RUN_DIR/assembled.h5`` into ``RUN_DIR/equilibrated.h5`` (skipped if complete)."""
    c0 = _time.process_time()
    run_dir = Path(run_dir)
    out = run_dir / OUTPUT
    if not force and checkpoint.is_complete(out, "equilibrate"):
        return out
    src = run_dir / ASSEMBLED
    checkpoint.require(src, "assemble", "run netforce assemble")
    override = dict(config or {})
    if method is not None:
        override["equilibrate"] = {**(override.get("equilibrate") or {}), "method": method}
    net, attrs, _ = load_network(src, "assemble", override)
    e = net.scene.equilibrate
    if e["refine_at"] == "end" and e["method"] != "static" and e["refine"]:
        raise ConfigError(f"equilibrate.refine_at = 'end' needs equilibrate.method = 'static', not {e['method']!r}")
    at_start = e["refine"] if e["refine_at"] == "start" else 0
    for _ in range(at_start):
        net, _ = refined(net, range(len(net.model.filaments)))
    if e["crosslink_nodes"]:
        net = with_crosslink_nodes(net, CROSSLINK_NODE_GAP)
    mech = equilibration_mechanics(net, solver)
    e0 = mech.elastic_energy()
    t0 = _time.perf_counter()
    attempted = 0  # Newton iterations of the Mechanics replaced by a refinement
    try:
        ck = PartialCheckpoint(run_dir / PARTIAL, mech, e, progress)
        stats = (_damped if e["method"] == "damped" else _static)(mech, e, progress, ck)
        for _ in range(e["refine"] - at_start):
            attempted += mech.counters.get("iterations", 0)
            net, mech, more = refined_equilibrium(net, range(len(net.model.filaments)), solver)
            for k in ("steps", "iterations", "halvings"):
                stats[k] += more[k]
    except NewtonFailure as err:
        raise EquilibrationError(f"equilibration ({e['method']}) failed: {err}") from None
    rn, rmax = mech.residual_norms()
    if e["method"] == "damped":
        net.time += stats["pseudo_time"]
    out_attrs = {"realization": int(attrs.get("realization", 0)), "method": e["method"],
                 "residual_norm": rn, "max_residual": rmax, "tolerance": e["tol"], "converged": bool(rn <= e["tol"]),
                 "iterations": stats["iterations"], "steps": stats["steps"], "halvings": stats["halvings"],
                 "relaxation_time_s": stats["pseudo_time"], "wall_time_s": _time.perf_counter() - t0,
                 "elastic_energy_aJ": mech.elastic_energy(), "assembled_elastic_energy_aJ": e0,
                 "refine": e["refine"], "refine_at": e["refine_at"], "crosslink_nodes": bool(e["crosslink_nodes"]),
                 "iterations_attempted": int(attempted + mech.counters.get("iterations", 0)),
                 "cpu_time_total_s": _time.process_time() - c0}
    finish_checks.equilibrated(net.model, out_attrs, f"{run_dir.name}/{OUTPUT}: ")
    net.save(out, "equilibrate", out_attrs)
    (run_dir / PARTIAL).unlink(missing_ok=True)
    return out


def equilibration_mechanics(net, solver=None):
    """The ``Mechanics`` of the equilibration: the pull's solver settings (float32 factors refined
    in double, factors reused by converging iterates, the increment test by an estimate with the
    last factors; docs/benchmarks.md section 28) and ``numerics.equilibrate.tol_inc``."""
    e = net.scene.equilibrate
    return Mechanics(net, solver=solver, mixed=e["newton"] == "mixed", single=True, reuse_factors=True,
                     estimate_increment=True, tol_inc=e["tol_inc"])


# a crosslink closer than this to a node stays inside its element (um): no elements shorter than
# the linker's diameter scale
CROSSLINK_NODE_GAP = 0.02
NEAREST_ITER = 8  # Newton iterations allowed for the nearest equilibrium of a refined network


def refined_equilibrium(net, filaments, solver=None):
    """``net`` with ``filaments`` refined (``refined``), brought back to static equilibrium.

    The refined state (the old equilibrium up to the triad interpolation error) is corrected by a
    regularized Newton solve of at most ``NEAREST_ITER`` iterations first: from this good guess it
    converges fast and finds the equilibrium nearest to the old one; the pseudo-time relaxation
    (which can drift along the soft modes of a floppy network) only if Newton fails.  Returns
    (refined network, its ``Mechanics``, statistics ``steps``, ``iterations``, ``halvings``,
    ``newton``); raises ``NewtonFailure`` when the relaxation fails too.
    """
    net, _ = refined(net, filaments)
    return nearest_equilibrium(net, solver)


def nearest_equilibrium(net, solver=None):
    """``net`` brought from a state near equilibrium (a refinement of one) to the static equilibrium
    nearest to it: Newton first, the relaxation if Newton fails (see ``refined_equilibrium``)."""
    e = net.scene.equilibrate
    mech = equilibration_mechanics(net, solver)
    saved = net.model.state()
    before = mech.counters.get("iterations", 0)
    try:
        mech.newton_static(e["regularization_time"], 1.0, e["tol"], min(e["max_iter"], NEAREST_ITER))
        return net, mech, {"steps": 0, "iterations": mech.counters["iterations"] - before, "halvings": 0,
                           "newton": True}
    except NewtonFailure:
        net.model.set_state(saved)
    st = mech.relax(1.0, e["tol"], dt0=e["dt"], growth=e["growth"], h_newton=e["regularization_time"],
                    max_steps=e["max_steps"], max_halvings=e["max_halvings"], max_iter=e["max_iter"])
    st["iterations"] = mech.counters["iterations"] - before  # the failed Newton attempt counts too
    return net, mech, {**st, "newton": False}


def _start_level(e):
    """Halvings of dt of either method's first step: ``start_halvings``, at most ``max_halvings``."""
    return min(e["start_halvings"], e["max_halvings"])


def _static(mech, e, progress, ck=None):
    bar = Progress(e["max_steps"], "equilibrate (static)", progress)
    resumed = ck.load() if ck is not None else None
    start = _relax_state(resumed) if resumed else None
    first = start.stats["steps"] if start else 0

    def show(k, dt, rn):
        bar.update(k, first, dt=f"{dt:.3g}s", residual=f"{rn:.2e}", newton=bar.iterations)

    with bar.watching_newton():
        st = mech.relax(1.0, e["tol"], dt0=e["dt"] / 2 ** _start_level(e), growth=e["growth"],
                        h_newton=e["regularization_time"],
                        max_steps=e["max_steps"], max_halvings=e["max_halvings"], max_iter=e["max_iter"],
                        on_step=show, step_max_iter=e["step_max_iter"], start=start,
                        on_resume_point=None if ck is None else lambda state: ck.save(_relax_attrs(state)))
    if bar.enabled:
        print(file=sys.stderr)
    return st


STATS = ("steps", "iterations", "halvings", "pseudo_time")  # statistics of both methods
RELAX_FIELDS = ("dt", "fails", "hold", "residual")  # of a RelaxState, stored as attributes relax_<field>


def _relax_attrs(state):
    """The partial checkpoint's attributes of a ``RelaxState``."""
    return {**state.stats, **{f"relax_{k}": getattr(state, k) for k in RELAX_FIELDS}}


def _relax_state(attrs):
    """The ``RelaxState`` stored by ``_relax_attrs``."""
    return RelaxState(*(attrs[f"relax_{k}"] for k in RELAX_FIELDS),
                      {k: attrs[k] for k in STATS + ("newton_finish",)})


class PartialCheckpoint:
    """The partial checkpoint of an equilibration, ``equilibrating.h5`` (stage ``equilibrate-partial``):
    the model state after the last finished step and the method's attributes (statistics, and for
    the static method the ``RelaxState`` as ``relax_*``).  ``load()`` sets the model to a matching
    partial's state and returns its attributes (None: start afresh); ``save(attrs)`` writes when
    ``checkpoint.interval_s()`` has passed since the last write (or the start)."""

    def __init__(self, path, mech, e, progress=True):
        self.path, self.mech, self.progress = Path(path), mech, progress
        h = hashlib.sha1(repr(sorted(e.items())).encode())
        for a in mech.model.state():
            h.update(np.ascontiguousarray(a).tobytes())
        self.digest = h.hexdigest()
        self.last = _time.perf_counter()

    def load(self):
        """The attributes of a matching partial (plain Python values; the model set to its state), else None."""
        if not self.path.exists():
            return None
        try:
            attrs, g = checkpoint.read(self.path, PARTIAL_STAGE)
            if attrs.get("source_digest") != self.digest:
                raise ConfigError("it belongs to another start (assembled state or equilibrate section changed)")
            f = g["filaments"]
            self.mech.model.set_state((f["node_position"], f["node_tangent"], f["node_quaternion"]))
        except (ConfigError, KeyError) as err:
            if self.progress:
                print(f"note: not resuming from {self.path.name}: {err}", file=sys.stderr)
            return None
        self.mech.counters["iterations"] = int(attrs["iterations_attempted"])  # failed solves included
        checkpoint.note_resumed(self.path, PARTIAL_STAGE)
        if self.progress:
            print(f"resuming {self.path.name}: {attrs['steps']} step(s) done", file=sys.stderr)
        return {k: v.item() if isinstance(v, np.generic) else v for k, v in attrs.items()}

    def save(self, attrs, final=False, resume_point=True):
        """Write the partial at a ``resume_point`` once the interval has passed (``final``: never,
        the stage's own file comes next)."""
        if final or not resume_point or _time.perf_counter() - self.last < checkpoint.interval_s():
            return
        r, t, q = self.mech.model.state()
        groups = {"filaments": {"node_position": (r, "um"), "node_tangent": (t, "1"), "node_quaternion": (q, "1")}}
        attrs = {**attrs, "iterations_attempted": self.mech.counters.get("iterations", 0), "source_digest": self.digest}
        checkpoint.write(self.path, PARTIAL_STAGE, groups, attrs,
                         config=self.mech.net.scene.raw)
        self.last = _time.perf_counter()


DAMPED_CARRY = ("substep_level", "substeps_in_row")  # the sub-step control carried to the next grid step


def _damped(mech, e, progress, ck=None):
    n = int(round(e["time"] / e["dt"]))
    bar = Progress(n, "equilibrate (damped)", progress)
    resumed = ck.load() if ck is not None else None
    stats = {k: resumed.get(k, 0) if resumed else 0 for k in STATS + DAMPED_CARRY}
    if not resumed:  # the first sub-step: dt / 2^start_halvings (a resumed run carries its own)
        stats["substep_level"] = _start_level(e)
    stats["pseudo_time"] = float(stats["pseudo_time"])
    first = bar.step = int(stats["steps"])
    with bar.watching_newton():
        _damped_steps(mech, e, bar, ck, stats, first, n)
    for k in DAMPED_CARRY:
        stats.pop(k)
    return stats


def _damped_steps(mech, e, bar, ck, stats, first, n):
    """Grid steps ``first`` .. n-1 of length dt, each in sub-steps dt / 2^level; ``level`` (and the
    count of converged sub-steps in a row) carried in ``stats`` from step to step and through a
    resume.  Raises NewtonFailure after ``max_halvings`` halvings."""
    dt, max_iter = e["dt"], e["max_iter"] if e["step_max_iter"] is None else e["step_max_iter"]
    level, in_row = int(stats["substep_level"]), int(stats["substeps_in_row"])
    for k in range(first, n):
        # the factors of step k - 1 serve step k's first tangent unless a resume may start at k
        reuse = not checkpoint.resume_point(k, e["checkpoint_every"])
        r = _damped_step(mech, e, k, level, in_row, max_iter, reuse)
        stats["iterations"] += r.iterations
        stats["halvings"] += r.cuts
        level, in_row = int(round(math.log2(dt / r.step))), r.in_row
        stats["steps"] += 1
        stats["pseudo_time"] += dt
        stats["substep_level"], stats["substeps_in_row"] = level, in_row
        bar.update(k + 1, first, residual=f"{mech.residual_norms()[0]:.2e}", substep=f"{dt / 2 ** level:.3g}s",
                   newton=bar.iterations)
        if ck is not None:
            ck.save(stats, final=k + 1 == n, resume_point=checkpoint.resume_point(k + 1, e["checkpoint_every"]))


def _damped_step(mech, e, k, level, in_row, max_iter, reuse_first=False):
    """Grid step k (of length dt) by ``continuation.advance`` in time: sub-steps dt / 2^level, a
    failed one halved down to dt / 2^max_halvings (then NewtonFailure), doubled after
    ``numerics.equilibrate.restore_after`` converged ones in a row (``in_row`` of them already made) that end on
    the doubled sub-step's grid; ``reuse_first``: each sub-step's first tangent on the last solve's
    factors.  Returns ``continuation.Reached`` (its ``step``, ``in_row``: what grid step k + 1
    starts with)."""
    dt = e["dt"]
    steps = continuation.Steps(dt / 2 ** level, min_step=dt / 2 ** e["max_halvings"], grow_after=e["restore_after"],
                               max_step=dt, align=True, snap=None)

    def exhausted(trial, err):
        raise NewtonFailure(f"damped step {k + 1} at t = {k * dt + trial.start:.6g} s: no convergence with sub-step "
                            f"{dt / 2 ** e['max_halvings']:.3g} s ({e['max_halvings']} halvings of {dt:g} s): {err}")

    return continuation.advance(lambda trial: mech.step(trial.step, 1.0, e["damped_tol"], max_iter, tol_inc=e["tol_inc"],
                                                        redo_ordinary=False, reuse_first=reuse_first),
                                0.0, dt, steps, mech.model.state, mech.model.set_state, until=dt * (1 - 1e-12),
                                last_resort=exhausted, in_row=in_row)

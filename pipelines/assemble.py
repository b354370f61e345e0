"""Stage 1, ``netforce assemble``: Brownian dynamics of filaments and linkers in a periodic box.

Per base step (4C order, model.md section 4): (1) implicit Euler step of the filaments with the
current crosslink beams (thermal noise drawn once per base step, halving on Newton failure);
(2) free linkers diffuse, bound ones follow their spots; (3) binding pass; (4) unbinding pass;
new crosslink beams join the next step.  What a scene does not need is skipped: no noise draws
at T = 0, no linker search at k_on = 0, no unbinding pass at k_off = 0.

Randomness: one generator per (seed, realization, stage, step, purpose) from
``numpy.random.SeedSequence`` -- results depend on none of worker count, resume point or order.
Checkpoints: ``assembling.h5`` every ``checkpoint_every`` steps (atomic), ``assembled.h5`` at the
end; a killed run resumes from the last partial checkpoint with identical results.
"""
import contextlib
import sys
import time as _time
from pathlib import Path

import numpy as np

from beamfem.brownian import DragCoefficients, ThermalNoise, ViscousDrag
from beamfem.dynamics import BrownianProblem, StepSettings
from beamfem.linsolve import make_solver
from beamfem.newton import REUSE_BELOW, NewtonSettings, observe
from pipelines import checkpoint, finish_checks
from pipelines.config import ConfigError
from pipelines.network import linkers as kin
from pipelines.network.state import Network
from pipelines.scene import parse_scene

STAGE_CODES = {"init": 0, "assemble": 1, "equilibrate": 2, "pull": 3}
OUTPUT = "assembled.h5"
PARTIAL = "assembling.h5"


def stage_rng(seed, realization, stage, step=0, purpose=0):
    """Independent generator keyed by (seed, realization, stage, step, purpose)."""
    return np.random.default_rng(np.random.SeedSequence([seed, realization, STAGE_CODES[stage], step, purpose]))


def brownian_problem(net, temperature_on=True, solver=None):
    """BrownianProblem for a network: HSR filaments, drag, noise (if kT > 0), crosslink beams."""
    s = net.scene
    c = DragCoefficients.cylinder(s.viscosity, s.drag_radius, s.spin_drag_factor)
    noise = ThermalNoise(net.model, c, s.kT) if (temperature_on and s.kT > 0) else None
    a = s.assemble
    # accuracy: a step is accepted when ||R|| <= tol_res ||F_noise|| (default 1e-5) and one solve
    # with the last factors estimates the state's remaining error below tol_inc (default 1e-4 um /
    # rad; estimate_increment), against ~0.1 um of thermal displacement per step: fewer Newton
    # iterations than tighter tolerances, an end state within far less than a step's thermal
    # displacement of theirs (docs/benchmarks.md, section 6)
    settings = StepSettings(max_halvings=a["max_halvings"], restore_after=a["restore_after"],
                            newton=NewtonSettings(tol_res=a["tol_res"], tol_inc=a["tol_inc"], max_iter=a["max_iter"],
                                                  reuse_factorization=a["reuse_factors"], reuse_below=REUSE_BELOW,
                                                  estimate_increment=True),
                            mixed=a["newton"] == "mixed")
    # the tangent's symmetric part factored (Cholesky), refined against the tangent: faster than
    # an LU of the tangent per step (docs/benchmarks.md, section 6)
    return BrownianProblem(net.model, ViscousDrag(net.model, c), noise, extra=[net.crosslinks],
                           solver=solver or make_solver("auto", symmetric="refine", single=a["factor_precision"] == "single"),
                           settings=settings)


def kinetics_step(net, params, dt, rng, temperature_on=True):
    """Linker moves, binding and unbinding after a converged mechanical step; True if links changed."""
    box = net.scene.box
    spot_pos, g1 = net.spot_states()
    if temperature_on and params.D > 0:
        kin.diffuse_free(net.linkers, params.D, dt, box, rng)
    kin.follow_spots(net.linkers, spot_pos, box)
    on = kin.binding_pass(net.linkers, net.spots, spot_pos, g1, box, params, dt, rng) if params.k_on > 0 else []
    off = kin.unbinding_pass(net.linkers, params, dt, rng, spot_pos, box) if params.k_off > 1e-8 else []
    return net.apply_events(on, off)


class Progress:
    """A one-line progress display on stderr (step or level, its numbers, wall time, ETA).

    ``watching_newton()``: while open, the line also shows the Newton solve in progress (iterations
    of the current step or level, the last residual norm and its target, elapsed time), refreshed
    at most every ``LIVE_S`` seconds: a long relaxation or a hard load level is not silent."""

    LIVE_S = 0.5

    def __init__(self, total_steps, label, enabled=True):
        self.total, self.label, self.enabled = total_steps, label, enabled and total_steps > 0
        self.t0 = _time.perf_counter()
        self.step, self.iterations, self.shown = 0, 0, 0.0

    def update(self, step, first, **info):
        self.step, self.iterations = step, 0
        if not self.enabled:
            return
        el = _time.perf_counter() - self.t0
        done = step - first
        eta = el / done * (self.total - step) if done > 0 else float("nan")
        extra = " ".join(f"{k}={v}" for k, v in info.items())
        print(f"\r{self.label} step {step}/{self.total} {extra} wall {el:.0f}s eta {eta:.0f}s   ",
              end="", file=sys.stderr, flush=True)
        if step == self.total:
            print(file=sys.stderr)

    def live(self, it, rn, target):
        """A Newton iterate of the step or level in progress (``beamfem.newton.observe`` callback)."""
        self.iterations += it > 0  # updates made (the first iterate is the start of a solve)
        now = _time.perf_counter()
        if now - self.shown < self.LIVE_S:
            return
        self.shown = now
        print(f"\r{self.label} step {min(self.step + 1, self.total)}/{self.total} running: newton {self.iterations} "
              f"residual {rn:.2e} (target {target:.1e}) wall {now - self.t0:.0f}s   ",
              end="", file=sys.stderr, flush=True)

    @contextlib.contextmanager
    def watching_newton(self):
        if not self.enabled:
            yield
            return
        with observe(self.live):
            yield


def _run_stats(stats, t0, c0):
    """Checkpoint attributes of the run so far (all runs of a resumed assembly together): Newton
    iterations, sub-steps, wall and process CPU seconds (``t0``, ``c0``: this run's start)."""
    return {"newton_iterations": stats["iterations"], "substeps": stats["substeps"],
            "wall_time_s": stats["wall"] + _time.perf_counter() - t0,
            "cpu_time_s": stats["cpu"] + _time.process_time() - c0}


def _refuse_other_scene(path, stage, config):
    """ConfigError if ``path`` is a complete checkpoint of another scene than ``config``: skipping
    to it, or resuming from it, would pass another network off as this one's."""
    if not checkpoint.is_complete(path, stage):
        return
    attrs, _ = checkpoint.read(path, stage)
    diff = checkpoint.scene_difference(attrs["config_yaml"], config)
    if diff:
        raise ConfigError(f"{str(path)!r} holds a network of another scene ({diff}); use another output "
                          "directory, or delete the file to start again")


def assemble(config, run_dir, realization=0, progress=True, solver=None):
    """Run (or resume) the assembly of one realization; returns the path of ``assembled.h5``."""
    scene = parse_scene(config)
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    out, partial = run_dir / OUTPUT, run_dir / PARTIAL
    _refuse_other_scene(out, "assemble", config)
    if checkpoint.is_complete(out, "assemble"):
        return out
    _refuse_other_scene(partial, "assemble-partial", config)
    seed = scene.seed
    # run statistics, carried over a resume: Newton iterations, sub-steps, wall and CPU seconds of all runs
    stats = {"iterations": 0, "substeps": 0, "wall": 0.0, "cpu": 0.0}
    if checkpoint.is_complete(partial, "assemble-partial"):
        net, pattrs, _ = Network.load(partial, scene, "assemble-partial")
        checkpoint.note_resumed(partial, "assemble-partial")
        stats = {"iterations": int(pattrs.get("newton_iterations", 0)), "substeps": int(pattrs.get("substeps", 0)),
                 "wall": float(pattrs.get("wall_time_s", 0.0)), "cpu": float(pattrs.get("cpu_time_s", 0.0))}
    else:
        net = Network.initial(scene, stage_rng(seed, realization, "init"))
    t0, c0 = _time.perf_counter(), _time.process_time()
    a = scene.assemble
    dt = a["dt"]
    n_steps = int(round(a["time"] / dt))
    problem = brownian_problem(net, solver=solver)
    params = net.linker_params()
    bar = Progress(n_steps, f"assemble r{realization}", progress)
    first = net.step
    stats["min_dt"] = dt
    while net.step < n_steps:
        k = net.step
        normals = problem.noise.draw(stage_rng(seed, realization, "assemble", k, 0)) if problem.noise else None
        info = problem.advance(dt, normals, time=net.time)
        for key in ("iterations", "substeps"):
            stats[key] += info[key]
        stats["min_dt"] = min(stats["min_dt"], info["min_dt"])
        if kinetics_step(net, params, dt, stage_rng(seed, realization, "assemble", k, 1)):
            problem.rebuild()
        net.step += 1
        net.time = net.step * dt
        bar.update(net.step, first, t=f"{net.time:.3g}s", crosslinks=net.crosslinks.n,
                   newton=info["iterations"], substeps=info["substeps"])
        if net.step % a["checkpoint_every"] == 0 and net.step < n_steps:
            net.save(partial, "assemble-partial", {"realization": realization, **_run_stats(stats, t0, c0)})
    finish_checks.finite_state(net.model, f"{run_dir.name}/{OUTPUT}: ")
    net.save(out, "assemble", {"realization": realization, "min_dt_s": stats["min_dt"], **_run_stats(stats, t0, c0)})
    partial.unlink(missing_ok=True)
    return out

"""Stage 3, ``netforce pull``: a point force of fixed direction on the equilibrated network.

The paper's protocol (:289-304), config section ``pull``, its solver tuning under
``numerics.pull`` (every key in ``docs/config.md``)::

    pull: {directions: [+t, -t, +n1, -n1, +n2, -n2], levels: null, filament: null, s: null,
           shell: 0.5, shell_frame: wrapped, pin: positions, mode: static, ramp_time: 1.0, dt: 0.01,
           prerefine: 0, refine_near: []}
    numerics:
      pull: {tol_res: 1.0e-8, max_iter: 25, max_cuts: 12, relax_steps: 2000, regularization_time: 1.0e4,
             prune: true, refine_rounds: 3, refine_psi: 1.0, relax_after_cuts: 0, newton: mixed,
             reuse_factors: true, redo_ordinary: first, relax_step_max_iter: 8, relax_step_rtol: 0.1}

* **Periodicity removed.**  Positions are stored unwrapped, so every filament is a continuous curve;
  during the pull nothing is wrapped or re-imaged any more and the box does not deform.  The
  connections that cross a face (elements of a filament that crosses it, crosslinks with a periodic
  shift) are kept as they are: each of them passes through the pinned shell.
* **Pinned shell.**  Every filament boundary node whose position, *wrapped into the box*
  (``shell_frame: wrapped``), lies within ``shell`` (0.5 um) of a box face gets zero displacement.
  The wrapped frame is the paper's: 4C keeps nodal positions in the box and measures the shell
  there (model.md section 5), so the shell is exactly the slab between the brown and the black box of
  the paper's figure 1C.  (``unwrapped`` pins nodes outside the inner box [shell, L - shell]^3 in
  the stored coordinates, which also holds every filament piece that pokes out of the box.)
  ``pin: positions`` (default) fixes the three position DOFs only ("zero displacement"); tangents
  and rotations stay free.  ``pin: all`` also fixes the rotation and tangent DOFs of those nodes.
* **Load point.**  Filament ``filament`` at reference arc length ``s`` (um, or ``start``/``mid``/
  ``end``); default: the midpoint of the filament whose midpoint (equilibrated, minimum image) is
  nearest the box centre.  The elongated scene uses ``filament: 0, s: end`` (the central filament
  is filament 0) with direction ``+t`` (outward at ``s = L``: tensile).
* **Directions** (fixed in space, dead load): ``+t``/``-t`` along the unit tangent r'/|r'| at the
  load point in the equilibrated state; ``+n1``/``-n1``, ``+n2``/``-n2`` along the normals
  ``n1 = normalize(e_k x t)`` (e_k the global axis least parallel to t) and ``n2 = t x n1``.
* **Experiments at other load points**: an entry ``DIR@AT`` of ``directions`` (AT = ``start``,
  ``mid``, ``end`` or an arc length in um) pulls along DIR at arc length AT of the same filament
  instead of ``s``; its output is ``pull_DIR@AT.h5``.  The elongated scene's ``[+t, -t@start]``
  are the two tensile pulls, one at each end of the central filament (20 pulls from 10 networks,
  as the paper).
* **Levels**: the force magnitude at which results are recorded, pN (default: 0.5, 1, 2, ..., 10,
  15, 20, 30, ..., 100 in ``mode: static``; in ``mode: dynamic`` every time step of the ramp to
  100 pN, 1, 2, ..., 100 at the paper's ``ramp_time`` 1 s and ``dt`` 0.01 s, as the paper records it).  ``mode: static`` (default): load continuation through the levels, each
  level a regularized Newton solve (iteration matrix ``K + C/regularization_time``, exact static
  residual; ``pipelines/mechanics.py``) from the previous level, the increment halved on failure
  ``relax_after_cuts`` times (default 0, at most ``max_cuts``), then a pseudo-time relaxation (past a
  limit point smaller load steps cannot help; its steps solved to ``relax_step_rtol`` = 0.1 of the
  static residual at their start, folded iterates ending it for the refinement round); converged
  when the static residual's 2-norm is below ``tol_res * F``.  ``mode: dynamic``: the paper's ramp, the force rising
  linearly to the last level over ``ramp_time`` with the filament drag (implicit Euler, step ``dt``
  and the level times), each step converged when its residual is below ``ramp_tol_res * F(t)``
  and its increment below ``ramp_tol_inc``.
* **Disconnected parts.**  Only filaments connected to the loaded filament through crosslinks are
  solved; all DOFs of the others are held (their state is carried over unchanged; they carry no
  load).  The loaded cluster must contain at least one pinned node.
* **Load-free parts** (``prune: true``, static mode only).  Parts of the loaded cluster hanging on a
  single connection (a node or a crosslink) that leads neither to the load nor to the shell --
  dangling filament ends beyond their last crosslink, filaments hanging on one crosslink -- carry
  no force or moment; they are left out of the solve and moved rigidly with their attachment before
  every recorded level (exact for a static equilibrium; ``pipelines/load_path.py``).  The viscous
  ramp keeps them: their drag loads the network.

* **Uniform refinement** (``prerefine``: n).  Every element of every filament is halved n times
  (``pipelines/network/refine.py``) and the network re-equilibrated at zero force before the
  pulls: the assembled network is the same, its filaments are discretized finer for the pull.
* **Refinement near the load** (``refine_near``: radii r_1, r_2, ... in um).  A filament with a
  boundary node within r_k of the load point (equilibrated state, minimum image) has its elements
  halved once for every such radius (``pipelines/network/refine.py: levels_near``); the others keep
  the equilibrated discretization.  The refined network is re-equilibrated at zero force once
  (``nearest_equilibrium``), kept in ``RUN/refined_near.h5`` and loaded by the network's other
  pulls (``cached_local_setup``).  The load deforms a region around its point: elements are fine
  where the filaments bend and coarse (the assembly's) in the far field, which carries little
  force (accuracy and run time against uniform refinement: ``docs/benchmarks.md``, section 16).
* **Adaptive refinement** (``refine_rounds``, ``refine_psi``).  A level that cannot be converged
  because a filament folds more tightly than its elements can represent (the triad interpolation
  of an element needs less than pi of rotation between its middle and end nodes) triggers a
  rerun on a network whose offending filaments (|Psi| > ``refine_psi`` rad at the last converged
  level) have their elements halved; the levels already reached are re-solved from their coarse
  solutions mapped onto the new elements (a few Newton iterations each); see ``run_adaptive``.

The stage's modules: ``pull_setup.py`` (load point, frame, pinned shell, loaded cluster),
``pull_continuation.py`` (the levels of one experiment: continuation, relaxation, the dynamic
ramp), ``pull_record.py`` (the recorded levels, the partial checkpoint), ``pull_refine.py``
(adaptive, uniform and near-load refinement).

Output ``pull_<direction>.h5``: layout in ``docs/hdf5.md``.
"""
from pathlib import Path


from pipelines import checkpoint, pull_record
from pipelines.config import ConfigError
from pipelines.equilibrate import OUTPUT as EQUILIBRATED, load_network
from pipelines.pull_refine import cached_local_setup, refined_setup, run_adaptive
from pipelines.pull_setup import PullSetup
from pipelines.scene import experiment


def output_name(direction):
    return f"pull_{direction}.h5"


def pull(run_dir, directions="all", config=None, progress=True, solver=None, force=False, realization=None):
    """Pulls of ``RUN_DIR/equilibrated.h5`` (``all``: the config's directions); list of output paths.

    Completed outputs are skipped unless ``force``; each file is written atomically at the end, and
    every finished level to ``pull_<experiment>.partial.h5`` (``pipelines/pull_record.py``), from
    which a killed pull resumes (``force``: from zero force).  A level that fails a finish check
    (``pipelines/finish_checks.py``) stops the pull before it is added to the partial.
    """
    run_dir = Path(run_dir)
    src = run_dir / EQUILIBRATED
    checkpoint.require(src, "equilibrate", "run netforce equilibrate")
    net, attrs, _ = load_network(src, "equilibrate", config)
    dirs = net.scene.pull["directions"] if directions in ("all", None) else \
        ([directions] if isinstance(directions, str) else list(directions))
    for d in dirs:
        experiment(d, "direction")  # ConfigError naming the bad one
    r = int(attrs.get("realization", 0)) if realization is None else realization
    todo = [d for d in dirs if force or not checkpoint.is_complete(run_dir / output_name(d), "pull")]
    for d in todo if force else ():
        pull_record.partial_path(run_dir / output_name(d)).unlink(missing_ok=True)
    _refuse_other_protocol(run_dir, [d for d in dirs if d not in todo], net.scene.pull["mode"])
    out = [run_dir / output_name(d) for d in dirs]
    equilibrium = net.model.state()
    for at in dict.fromkeys(experiment(d)[1] for d in todo):  # one set-up per load point, in order
        net.model.set_state(equilibrium)
        setup = PullSetup(net, solver, at)
        for _ in range(setup.p["prerefine"]):  # every element halved, re-equilibrated (refined_setup)
            setup = refined_setup(setup, range(len(net.model.filaments)))
        if setup.p["refine_near"]:
            setup = cached_local_setup(run_dir, setup, progress)
        for d in todo:
            if experiment(d)[1] == at:
                run_adaptive(setup, d, run_dir / output_name(d), r, progress)
    return out


def _refuse_other_protocol(run_dir, finished, mode):
    """ConfigError if a finished pull file to be skipped holds another ``mode`` than the one asked
    for: skipping it would pass a static pull off as a dynamic one (or back), e.g. when comparing
    the protocols in a campaign directory."""
    import h5py

    for d in finished:
        path = run_dir / output_name(d)
        with h5py.File(path, "r") as f:
            stored = str(f.attrs.get("mode", "static"))
        if stored != mode:
            raise ConfigError(f"pull.mode: {str(path)!r} already holds a complete {stored!r} pull and pull.mode is "
                              f"{mode!r}; pass --force to replace it, or pull in a copy of the run directory")

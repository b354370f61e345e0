"""Refinement of a pull's network: adaptive rounds when filaments fold (``run_adaptive``), uniform
halving (``refined_setup``) and refinement near the load point, cached per network
(``cached_local_setup``)."""
import os
import sys
import time as _time
from pathlib import Path

import numpy as np

from beamfem._rotations import quat_mul_rows
from beamfem.newton import NewtonFailure
from pipelines import pull_record
from pipelines.config import ConfigError
from pipelines.equilibrate import nearest_equilibrium, refined_equilibrium
from pipelines.network.refine import element_rotation_angles, levels_near, refined_levels, refined_state
from pipelines.pull_continuation import PullError, run_pull
from pipelines.pull_setup import PullSetup


def run_adaptive(setup, direction, out_path, realization=0, progress=True):
    """``run_pull``, refining filaments that fold too tightly when a level cannot be converged.

    On a ``PullError`` the filaments with an element whose end-to-middle rotation |Psi| exceeds
    ``pull.refine_psi`` at the last converged level (or in the failed iterates) get their elements
    halved (``pipelines/network/refine.py``), the refined network is re-equilibrated at zero force
    from the equilibrated state, and the pull runs again on it; at most ``pull.refine_rounds``
    times.  The rerun keeps what the failed attempt learned: the solutions it reached, mapped onto
    the refined elements (exact centreline, ``mapped_states``), are offered as guesses; a level
    whose direct continuation step fails is solved from its guess before any step cut or
    relaxation (``_reach_level``).  (Tried first as the start of every level, the guesses were on
    another branch at paper scale and cost 25 failed iterations a level.)  Every recorded level is
    solved on the final discretization, which the output records.
    """
    p = setup.p
    refined_filaments, warm, rounds = [], (), []
    t0, c0 = _time.perf_counter(), _time.process_time()
    partial = pull_record.partial_path(out_path)
    source = pull_record.digest(setup, direction)
    point = pull_record.load(partial, source, progress)
    if point is not None:  # the recorded refinement rounds, redone (deterministic)
        for bad in point.rounds:
            setup = refined_setup(setup, bad)
            refined_filaments += bad
            rounds.append(bad)
        warm = point.warm
    for k in range(len(rounds), p["refine_rounds"] + 1):
        ck = pull_record.LevelCheckpoint(partial, source, direction, rounds, warm, setup.net.scene.raw,
                                         p["checkpoint_every"] if p["mode"] == "dynamic" else 1)
        try:
            path = run_pull(setup, direction, out_path, realization, progress,
                            refinement={"rounds": k, "filaments": sorted(refined_filaments), "t0": t0, "c0": c0}, warm=warm,
                            resume=point, checkpoint=ck)
            partial.unlink(missing_ok=True)
            return path
        except PullError as err:
            point = None
            angles = element_rotation_angles(setup.model)
            if len(setup.last_worst_rotation) == len(angles):  # the failed iterates count too
                angles = np.maximum(angles, setup.last_worst_rotation)
            ef = setup.net.element_filament()
            bad = sorted(set(np.unique(ef[angles > p["refine_psi"]]).tolist()))
            if k == p["refine_rounds"] or not bad:
                raise PullError(f"{err} [after {k} refinement round(s); largest element rotation "
                                f"|Psi| = {angles.max():.3f} rad]") from None
            if progress:
                print(f"\n{direction}: {err}\n  refining filaments {bad} (|Psi| up to {angles.max():.2f} rad); "
                      f"the {len(getattr(err, 'states', []))} level(s) reached are offered as guesses", file=sys.stderr)
            refined_filaments += bad
            rounds.append(bad)
            new = refined_setup(setup, bad)
            warm = mapped_states(setup, new, bad, getattr(err, "states", []))
            setup = new


def mapped_states(old_setup, new_setup, filaments, states):
    """Guesses on ``new_setup``'s model (``filaments`` refined) from ``states`` of ``old_setup``'s.

    The coarse solution's displacement from its equilibrated state, both mapped onto the refined
    elements, is added to the refined network's own equilibrated state (rotations composed:
    ``q = q_k q_eq^-1 q_ref``), so that pinned and held fields keep their reference values.
    """
    old, new = old_setup.model, new_setup.model
    saved = old.state()

    def mapped(st):
        old.set_state(st)
        return refined_state(old, new, filaments)

    r_eq, t_eq, q_eq = mapped(old_setup.reference_state)
    r_ref, t_ref, q_ref = new_setup.reference_state
    out = []
    for st in states:
        r, t, q = mapped(st)
        q_new = quat_mul_rows(quat_mul_rows(q, q_eq * np.array([1.0, -1.0, -1.0, -1.0])), q_ref)
        out.append((r_ref + (r - r_eq), t_ref + (t - t_eq), q_new / np.linalg.norm(q_new, axis=1)[:, None]))
    old.set_state(saved)
    new.set_state(new_setup.reference_state)
    return out


LOCAL_STAGE = "refine_near"  # checkpoint stage of the network refined near a load point


def local_setup_path(run_dir, at=None):
    return Path(run_dir) / ("refined_near.h5" if at is None else f"refined_near@{at}.h5")


def cached_local_setup(run_dir, setup, progress=False):
    """``locally_refined_setup`` computed once per equilibrated network and load point: the refined,
    re-equilibrated network is kept in ``RUN_DIR/refined_near[@AT].h5`` (its key: the equilibrium,
    the supports, the load point and the radii) and loaded by every later pull of that network.
    An exclusive ``flock`` on ``<file>.lock`` makes a concurrent pull of the same network wait for
    the one computing it instead of computing it twice."""
    import fcntl
    import hashlib
    from pipelines.network.state import Network
    h = hashlib.sha1(pull_record.digest(setup, "").encode())
    h.update(np.asarray(setup.p["refine_near"], float).tobytes())
    key, path = h.hexdigest(), local_setup_path(run_dir, setup.at)
    fd = os.open(path.with_name(path.name + ".lock"), os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        if path.is_file():
            try:
                net, attrs, _ = Network.load(path, setup.net.scene, LOCAL_STAGE)
            except ConfigError:  # partial, damaged or another stage's file: recomputed below
                attrs = {}
            if attrs.get("key") == key:
                return PullSetup(net, setup.solver, setup.at)
        new = locally_refined_setup(setup, setup.p["refine_near"], progress)
        new.net.save(path, LOCAL_STAGE, {"key": key, "refine_near_um": np.asarray(setup.p["refine_near"], float),
                                         "attribute_units": "refine_near_um: um"})
        return new
    finally:
        os.close(fd)  # releases the lock


def locally_refined_setup(setup, radii, progress=False):
    """A ``PullSetup`` on the network refined near the load point (``pull.refine_near``: radii, um;
    ``levels_near``), re-equilibrated at zero force once after all halvings."""
    levels = levels_near(setup.net, setup.load_point0, radii)
    setup.model.set_state(setup.reference_state)
    net = refined_levels(setup.net, levels)
    try:
        net, _, stats = nearest_equilibrium(net, setup.solver)
    except NewtonFailure as err:
        raise PullError(f"the network refined near the load point could not be re-equilibrated: {err}") from None
    if progress:
        counts = np.bincount(levels, minlength=len(radii) + 1)
        print(f"refined near the load point: filaments halved 0..{len(radii)} times: {counts.tolist()}; "
              f"{net.model.elements.n} elements; re-equilibrated in {stats['iterations']} Newton iteration(s)",
              file=sys.stderr)
    return PullSetup(net, setup.solver, setup.at)


def refined_setup(setup, filaments):
    """A ``PullSetup`` on the network with ``filaments`` refined, re-equilibrated at zero force.

    The refined state (the old equilibrium up to the triad interpolation error) is corrected by a
    regularized Newton solve first: it finds the equilibrium nearest to the old one, so that the
    old pull's displacements stay valid guesses (``mapped_states``); damped relaxation, which can
    drift along the soft modes of a floppy network, only if Newton fails."""
    setup.model.set_state(setup.reference_state)
    try:
        net, _, _ = refined_equilibrium(setup.net, filaments, setup.solver)
    except NewtonFailure as err:
        raise PullError(f"the refined network could not be re-equilibrated: {err}") from None
    return PullSetup(net, setup.solver, setup.at)

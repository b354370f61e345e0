"""The recorded levels of a pull (``Recorder``: the rows of the output's group ``levels``), their
per-level checkpoints ``pull_<experiment>.partial.h5``, and the resume from them.

After every recorded level the pull writes (atomically, ``pipelines/checkpoint.py``, root
``stage = pull-partial``): the recorded rows so far (group ``levels``, the final file's layout),
the model state at every recorded level (group ``states``: ``r`` (k, nn, 3) um, ``t`` (k, nn, 3),
``q`` (k, nn, 4)), the refinement history (group ``refinement``: ``round_sizes`` and the
flattened ``filaments`` refined in each round, in order) and the warm-start guesses of the
current round (group ``warm``, same layout as ``states``).  A killed or interrupted pull resumes
after its last recorded level: it redoes the deterministic set-up (load point, pins, the recorded
refinement rounds), puts the model in the recorded state and continues the load path from there.
The continuation from a level depends on nothing but the state at that level (the Newton solves
and the linear solvers start afresh at every level), so the finished file equals that of an
uninterrupted run, dataset for dataset (``levels/wall_time_s`` aside).

A partial belongs to one pull: its ``source_digest`` (SHA-1 of the equilibrated state, the fixed
DOFs, the load point, the levels, the mode and the experiment) must match the pull about to run;
a partial of another pull (an equilibration redone, another ``pull`` section) is set aside and the
pull starts from zero force.
"""
import hashlib
import sys
import time as _time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from beamfem import post
from pipelines import checkpoint, finish_checks
from pipelines.config import ConfigError
from pipelines.pull_setup import centre_positions

STAGE = "pull-partial"


def partial_path(out_path):
    """``pull_+t.partial.h5`` beside ``pull_+t.h5``."""
    out_path = Path(out_path)
    return out_path.with_name(out_path.name[:-len(".h5")] + ".partial.h5")


def digest(setup, token):
    """SHA-1 (hex) of what determines a pull's path: equilibrium, supports, load point, protocol."""
    h = hashlib.sha1()
    for a in (*setup.reference_state, setup.fixed, np.array([setup.element, setup.xi]),
              np.asarray(setup.p["levels"], float)):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(f"{token}|{setup.p['mode']}|{setup.p['ramp_time']}|{setup.p['dt']}".encode())
    return h.hexdigest()


@dataclass
class ResumePoint:
    """What a partial holds: rows (name -> array), states and warm guesses (lists of (r, t, q)),
    the refinement rounds (lists of filament ids)."""
    rows: dict
    states: list
    warm: list
    rounds: list

    @property
    def levels_done(self):
        return len(self.states)


def _stack(states):
    if not states:
        return np.zeros((0, 0, 3)), np.zeros((0, 0, 3)), np.zeros((0, 0, 4))
    return tuple(np.stack([s[i] for s in states]) for i in range(3))


def _unstack(g):
    return [(g["r"][i].copy(), g["t"][i].copy(), g["q"][i].copy()) for i in range(len(g["r"]))]


class LevelCheckpoint:
    """Called by the ``Recorder`` after every recorded level: writes the partial file once
    ``checkpoint.interval_s()`` of wall time has passed since the last write (or the start), and
    holds the level otherwise: a partial holds every level so far, so writing it at every one of
    the dynamic ramp's 100 levels costs time growing with the square of their number.  ``flush``
    writes what is held (a failing level, a failed or interrupted pull: nothing reached is lost).
    Both write only resume points, a multiple of ``every`` levels (``checkpoint.resume_point``: the
    ramp's steps start on the last step's factors except after such a point, so a resumed ramp
    equals the uninterrupted one; a static pull resumes at every level, ``every`` = 1)."""

    def __init__(self, path, source_digest, token, rounds, warm, config, every=1):
        self.path, self.digest, self.token = Path(path), source_digest, token
        self.rounds, self.warm, self.config = [list(r) for r in rounds], list(warm), config
        self.every = int(every)
        self.last, self.written = _time.perf_counter(), 0  # time of the last write, its levels

    def __call__(self, rec):
        n = len(rec.states)
        if checkpoint.resume_point(n, self.every) and _time.perf_counter() - self.last >= checkpoint.interval_s():
            self.write(rec, n)

    def flush(self, rec, levels=None):
        """Write the first ``levels`` (default: all) recorded levels, down to the last resume point
        among them, if the partial lacks some."""
        n = (len(rec.states) if levels is None else levels) // self.every * self.every
        if n > self.written:
            self.write(rec, n)

    def write(self, rec, n):
        levels = {k: (v[0][:n], *v[1:]) for k, v in rec.groups()["levels"].items()}
        r, t, q = _stack(rec.states[:n])
        wr, wt, wq = _stack(self.warm)
        sizes = np.array([len(x) for x in self.rounds], np.int64)
        flat = np.array([f for x in self.rounds for f in x], np.int64)
        groups = {"levels": levels,
                  "states": {"r": (r, "um"), "t": (t, "1"), "q": (q, "1")},
                  "warm": {"r": (wr, "um"), "t": (wt, "1"), "q": (wq, "1")},
                  "refinement": {"round_sizes": (sizes, "1"), "filaments": (flat, "1")}}
        attrs = {"experiment": self.token, "levels_done": n, "source_digest": self.digest}
        checkpoint.write(self.path, STAGE, groups, attrs, config=self.config)
        self.last, self.written = _time.perf_counter(), n


def load(path, source_digest, progress=True):
    """The ``ResumePoint`` of a partial matching ``source_digest``; None if there is none.

    A partial that is unreadable, incomplete or of another pull is left in place and ignored (it
    is overwritten by the first level of the new pull): it is never the reason a pull fails."""
    path = Path(path)
    if not path.exists():
        return None
    try:
        attrs, g = checkpoint.read(path, STAGE)
        if attrs.get("source_digest") != source_digest:
            raise ConfigError(f"{str(path)!r} belongs to another pull (equilibrium or pull section changed)")
        sizes, flat = g["refinement"]["round_sizes"], g["refinement"]["filaments"]
        bounds = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        rounds = [flat[a:b].tolist() for a, b in zip(bounds[:-1], bounds[1:])]
        point = ResumePoint(dict(g["levels"]), _unstack(g["states"]), _unstack(g["warm"]), rounds)
    except (ConfigError, KeyError) as err:
        if progress:
            print(f"note: not resuming from {path.name}: {err}", file=sys.stderr)
        return None
    checkpoint.note_resumed(path, STAGE)
    if progress:
        print(f"resuming {path.name}: {point.levels_done} level(s) done, "
              f"{len(rounds)} refinement round(s)", file=sys.stderr)
    return point


def restore(rec, point):
    """Put the recorded levels of ``point`` into ``rec`` and the model in the last one's state;
    returns the index of the next level."""
    for k in rec.rows:
        rec.rows[k] = list(point.rows[k])
    rec.states = [tuple(a.copy() for a in s) for s in point.states]
    if point.states:
        rec.setup.model.set_state(tuple(a.copy() for a in point.states[-1]))
        rec.t0 = _time.perf_counter() - float(point.rows["wall_time_s"][-1])
    return point.levels_done


# --- the recorder -------------------------------------------------------------------------------

def _rotmats(q):
    """Rotation matrices (n, 3, 3) of unit quaternions (n, 4) = (w, x, y, z)."""
    w, x, y, z = q.T
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                     np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                     np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], 1)


def element_axial_forces(model):
    """Axial force N = EA (Gamma_1 - Gamma_0,1) at every element centre (xi = 0), pN, vectorized.

    At xi = 0 the Hermite derivative is dr/dxi = 3/4 (r2 - r1) - l/8 (t1 + t2), the interpolated
    triad is the middle node's (Psi(0) = 0) and Gamma_0 is the reference strain stored at the middle
    force (Lobatto) point; equals ``beamfem.post.element_centre_axial_force`` (tested).
    """
    el = model.elements
    n, l = el.nodes, el.l[:, None]
    r, t = model.node_r, model.node_t
    drdxi = 0.75 * (r[n[:, 1]] - r[n[:, 0]]) - l / 8.0 * (t[n[:, 0]] + t[n[:, 1]])
    rp = drdxi / el.jf[:, 1:2]
    g1 = _rotmats(model.node_q[n[:, 2]])[:, :, 0]
    return el.cf[:, 0] * (np.einsum("ij,ij->i", g1, rp) - el.g0[:, 1, 0])


class Recorder:
    def __init__(self, setup, mech):
        self.setup, self.mech = setup, mech
        m = setup.model
        self.r0 = m.node_r.copy()
        self.E0 = mech.elastic_energy()
        self.rows = {k: [] for k in ("force_pN", "load_point_displacement", "iterations", "iterations_attempted",
                                     "reaction_sum",
                                     "elastic_energy", "residual_norm", "node_displacement",
                                     "element_axial_force", "element_energy", "crosslink_force", "wall_time_s")}
        self.reference = {
            "element_axial_force": (element_axial_forces(m), "pN", "axial force N at element centres"),
            "element_energy": (m.element_energies(), "aJ", "axial, shear, torsion, bending"),
            "element_centre": (centre_positions(m), "um", "unwrapped"),
            "node_position": (self.r0.copy(), "um", "unwrapped; NaN on middle nodes"),
            "load_point": (setup.load_point0, "um", "unwrapped"),
            "crosslink_force": (self._link_forces(), "pN", "material N, Q2, Q3"),
            "elastic_energy": (self.E0, "aJ", "filaments + crosslinks, equilibrated state"),
        }
        self.t0 = _time.perf_counter()
        self.states = []  # model state at every recorded level (warm starts after a refinement)
        self.attempted = mech.counters.get("iterations", 0)
        self.checkpoint = None  # called with the recorder after every level (pull_record.LevelCheckpoint)
        self.check = None  # finish_checks.PullChecks: a level that fails them is not checkpointed

    def _link_forces(self):
        links = self.mech.links
        return links.forces()[1] if links.n else np.zeros((0, 3))

    def record(self, F, iterations):
        s, m, mech = self.setup, self.setup.model, self.mech
        s.carry()
        R = mech.static_residual()
        pos = post.point_values(m, s.element, s.xi)["position"]
        row = self.rows
        row["force_pN"].append(F)
        row["load_point_displacement"].append(pos - s.load_point0)
        row["iterations"].append(iterations)
        done = mech.counters.get("iterations", 0)
        row["iterations_attempted"].append(done - self.attempted)
        self.attempted = done
        row["reaction_sum"].append(R[s.pinned_r].reshape(-1, 3).sum(axis=0))
        ee = m.element_energies()  # once per level: the energy sum and the per-element record
        le, lf = mech.links.forces() if mech.links.n else (np.zeros(0), np.zeros((0, 3)))
        row["elastic_energy"].append(float(ee.sum() + (le.sum() if mech.links.n else 0.0)) - self.E0)
        row["residual_norm"].append(float(np.linalg.norm(R[mech.free])))
        row["node_displacement"].append(m.node_r - self.r0)
        row["element_axial_force"].append(element_axial_forces(m))
        row["element_energy"].append(ee)
        row["crosslink_force"].append(lf)
        row["wall_time_s"].append(_time.perf_counter() - self.t0)
        self.states.append(m.state())
        if self.check is not None:
            try:
                self.check(self.rows)
            except finish_checks.FinishCheckError:
                if self.checkpoint is not None:  # the levels before the failing one
                    self.checkpoint.flush(self, len(self.states) - 1)
                raise
        if self.checkpoint is not None:
            self.checkpoint(self)

    def groups(self):
        r = {k: np.array(v) for k, v in self.rows.items()}
        ncl = self.mech.links.n
        if ncl == 0:
            r["crosslink_force"] = np.zeros((len(r["force_pN"]), 0, 3))
        levels = {
            "force_pN": (r["force_pN"], "pN", "force magnitude at the recorded levels"),
            "load_point_displacement": (r["load_point_displacement"], "um", "from the equilibrated state"),
            "iterations": (r["iterations"], "1", "Newton iterations since the previous level"),
            "iterations_attempted": (r["iterations_attempted"], "1",
                                     "Newton iterations since the previous level, failed solves included"),
            "reaction_sum": (r["reaction_sum"], "pN", "sum of the reaction forces on the pinned shell"),
            "elastic_energy": (r["elastic_energy"], "aJ", "total elastic energy minus the equilibrated one"),
            "residual_norm": (r["residual_norm"], "pN", "2-norm of the static residual at the free DOFs"),
            "node_displacement": (r["node_displacement"], "um", "from the equilibrated state; NaN on middle nodes"),
            "element_axial_force": (r["element_axial_force"], "pN", "axial force N at element centres"),
            "element_energy": (r["element_energy"], "aJ", "axial, shear, torsion, bending per element"),
            "crosslink_force": (r["crosslink_force"], "pN", "material N, Q2, Q3 of every crosslink"),
            "wall_time_s": (r["wall_time_s"], "s", "wall time when the level was reached"),
        }
        s = self.setup
        pull = {"pinned_nodes": (s.pinned, "1", "node ids in the pinned shell (of the loaded cluster)"),
                "cluster_filaments": (np.nonzero(s.in_cluster)[0], "1", "filaments solved (connected to the loaded one)")}
        return {"levels": levels, "reference": self.reference, "pull": pull}

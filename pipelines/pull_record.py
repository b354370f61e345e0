"""Per-level checkpoints of a pull, ``pull_<experiment>.partial.h5``, and the resume from them.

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

from pipelines import checkpoint
from pipelines.config import ConfigError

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
    """Called by the ``Recorder`` after every recorded level: writes the partial file."""

    def __init__(self, path, source_digest, token, rounds, warm, config):
        self.path, self.digest, self.token = Path(path), source_digest, token
        self.rounds, self.warm, self.config = [list(r) for r in rounds], list(warm), config

    def __call__(self, rec):
        levels = rec.groups()["levels"]
        r, t, q = _stack(rec.states)
        wr, wt, wq = _stack(self.warm)
        sizes = np.array([len(x) for x in self.rounds], np.int64)
        flat = np.array([f for x in self.rounds for f in x], np.int64)
        groups = {"levels": levels,
                  "states": {"r": (r, "um"), "t": (t, "1"), "q": (q, "1")},
                  "warm": {"r": (wr, "um"), "t": (wt, "1"), "q": (wq, "1")},
                  "refinement": {"round_sizes": (sizes, "1"), "filaments": (flat, "1")}}
        attrs = {"experiment": self.token, "levels_done": len(rec.states), "source_digest": self.digest}
        checkpoint.write(self.path, STAGE, groups, attrs, config=self.config)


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

"""The dynamic ramp's resume points (``pull.checkpoint_every``): its steps start on the factors of
the step before, except after every ``checkpoint_every``-th recorded level, where a resume may
start and the step factors afresh; the partial holds only such points, so an interrupted ramp,
resumed, equals the uninterrupted one bit for bit.

The network: ``test_pull``'s builder (16 filaments of 3 um in a 3 um box, crosslinked where spots
are closer than 0.4 um), equilibrated statically; a ramp to 5 pN in 10 steps of 0.01 s, each
step a recorded level.
"""
import shutil

import h5py
import numpy as np
import pytest

from pipelines import checkpoint, pull_record
from pipelines.analysis.synthetic import crosslinked_network
from pipelines.equilibrate import equilibrate
from pipelines.mechanics import Mechanics
from pipelines.pull import pull

EVERY = 3
RAMP = {"pull": {"mode": "dynamic", "levels": [0.5 * (k + 1) for k in range(10)], "ramp_time": 0.1, "dt": 0.01,
                 "checkpoint_every": EVERY}}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("ramp")
    cfg = {"seed": 3, "box": [3.0] * 3, "filaments": {"count": 16, "length": 3.0, "elements": 3},
           "linkers": {"count": 0}, "assemble": {"time": 0.0}}
    crosslinked_network(cfg, 0, 0.4, 5).save(d / "assembled.h5", "assemble", {"realization": 0})
    equilibrate(d, progress=False)
    return d


def copy_run(run, dest):
    dest.mkdir()
    shutil.copy(run / "equilibrated.h5", dest / "equilibrated.h5")
    return dest


def datasets(path):
    with h5py.File(path, "r") as f:
        out = {}
        f.visititems(lambda k, v: out.__setitem__(k, v[()]) if isinstance(v, h5py.Dataset) else None)
    out.pop("levels/wall_time_s")
    return out


def test_ramp_steps_reuse_factors_except_after_a_resume_point(run, tmp_path, monkeypatch):
    flags, real = [], Mechanics.step

    def step(self, *a, reuse_first=False, **k):
        flags.append(reuse_first)
        return real(self, *a, reuse_first=reuse_first, **k)
    monkeypatch.setattr(Mechanics, "step", step)
    pull(copy_run(run, tmp_path / "a"), "+t", RAMP, progress=False)
    assert len(flags) == 10  # one implicit Euler step per level, none halved
    assert flags == [k % EVERY != 0 for k in range(10)]


def test_an_interrupted_ramp_resumes_to_the_uninterrupted_result(run, tmp_path, monkeypatch):
    """Interrupted after level 5: the partial holds levels 1-3 (the last resume point), the
    resumed ramp redoes 4-5 from level 3's state with fresh factors, as the uninterrupted ramp did
    there; every dataset of the finished files equal (wall times aside)."""
    monkeypatch.setenv(checkpoint.INTERVAL_ENV, "0")
    whole = pull(copy_run(run, tmp_path / "whole"), "+t", RAMP, progress=False)[0]
    cut = copy_run(run, tmp_path / "cut")
    real = pull_record.Recorder.record

    def record(self, F, iterations):
        real(self, F, iterations)
        if len(self.states) == 5:
            raise KeyboardInterrupt
    monkeypatch.setattr(pull_record.Recorder, "record", record)
    with pytest.raises(KeyboardInterrupt):
        pull(cut, "+t", RAMP, progress=False)
    partial = pull_record.partial_path(cut / "pull_+t.h5")
    attrs, _ = checkpoint.read(partial, pull_record.STAGE)
    assert attrs["levels_done"] == EVERY
    monkeypatch.setattr(pull_record.Recorder, "record", real)
    resumed = pull(cut, "+t", RAMP, progress=False)[0]
    assert not partial.exists()
    a, b = datasets(whole), datasets(resumed)
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)

"""Checkpoint format versions: every file records ``format_version``; format-0 files (no such
attribute; ``tests/data/format0``, written by the code of commit 7ed9f74) still load and every stage
continues from them; a file of an unknown later version is refused with a message naming it."""
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from pipelines import checkpoint
from pipelines.assemble import assemble
from pipelines.config import ConfigError, load_yaml
from pipelines.equilibrate import scene_of
from pipelines.network.state import Network
from pipelines.pull import pull

DATA = Path(__file__).resolve().parent / "data" / "format0"
FILES = {"assembling.h5": "assemble-partial", "assembled.h5": "assemble", "equilibrated.h5": "equilibrate",
         "pull_+t.h5": "pull"}


@pytest.mark.parametrize("name, stage", FILES.items())
def test_format0_files_load(name, stage):
    attrs, groups = checkpoint.read(DATA / name, stage)
    assert "format_version" not in attrs
    net, _, _ = Network.load(DATA / name, scene_of(DATA / name), stage)
    assert net.crosslinks.n == len(groups["crosslinks"]["reference_length"]) > 0
    np.testing.assert_array_equal(net.model.node_q, groups["filaments"]["node_quaternion"])


def test_format0_partial_resumes_and_new_files_record_the_version(tmp_path):
    shutil.copy(DATA / "assembling.h5", tmp_path)
    out = assemble(load_yaml(DATA / "scene.yaml"), tmp_path, progress=False)
    attrs, _ = checkpoint.read(out, "assemble")
    assert attrs["format_version"] == checkpoint.FORMAT_VERSION and attrs["step"] == 30
    assert attrs["newton_iterations"] > checkpoint.read(DATA / "assembling.h5")[0]["newton_iterations"]


def test_format0_equilibrated_network_is_pulled(tmp_path):
    shutil.copy(DATA / "equilibrated.h5", tmp_path)
    (path,) = pull(tmp_path, ["+t"], {"pull": {"levels": [1.0]}}, progress=False)
    attrs, groups = checkpoint.read(path, "pull")
    assert attrs["format_version"] == checkpoint.FORMAT_VERSION
    assert groups["levels"]["force_pN"].tolist() == [1.0]


def test_a_later_format_is_refused_with_its_version(tmp_path):
    p = tmp_path / "assembled.h5"
    shutil.copy(DATA / "assembled.h5", p)
    with h5py.File(p, "a") as f:
        f.attrs["format_version"] = 99
    with pytest.raises(ConfigError, match="format_version 99"):
        checkpoint.read(p, "assemble")

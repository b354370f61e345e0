"""pipelines.kernel_manifest: the list of entry points that `netforce warmup`'s second process
compiles is the warm-up scene's, and its types survive the round trip through JSON."""
import subprocess
import sys

import pytest
from numba.core import types

from pipelines import kernel_manifest as M
from pipelines import warmup as W


@pytest.mark.parametrize("t", [types.float64, types.int64, types.intp, types.boolean, types.float32,
                               types.Array(types.float64, 2, "C"), types.Array(types.int64, 1, "A"),
                               types.Array(types.float32, 3, "F", readonly=True)])
def test_argument_types_round_trip(t):
    assert M.decode_type(M.encode_type(t)) == t


def test_a_type_without_a_manifest_form_is_refused():
    with pytest.raises(TypeError, match="no manifest form"):
        M.encode_type(types.UniTuple(types.float64, 3))


def test_the_manifest_lists_the_entry_points_of_the_warmup_scene():
    """Exact: read in a fresh process on the cache this one filled (a cold process would also list
    the callees it compiled).  Fails when a kernel's signature changes: rewrite the manifest with
    `python -m pipelines.kernel_manifest --write`."""
    assert M.dumped() == M.load()


def test_every_listed_entry_point_compiles_from_its_signature():
    assert M.compile_listed(M.load()) >= 0  # raises if a kernel or a type is gone


def test_a_failed_compiling_child_is_reported_and_not_fatal(capsys):
    child = subprocess.Popen([sys.executable, "-c", "import sys; sys.exit('boom')"], stderr=subprocess.PIPE,
                             text=True)
    W._join_helper(child, progress=True)
    assert "compiling child process failed (boom)" in capsys.readouterr().err


@pytest.mark.parametrize("cores, load, jobs", [(2, 0.3, 2), (2, 1.0, 2), (2, 1.6, 1), (1, 0.0, 1), (8, 5.0, 2)])
def test_a_second_compiling_process_only_on_an_idle_core(monkeypatch, cores, load, jobs):
    monkeypatch.setattr(W.os, "cpu_count", lambda: cores)
    monkeypatch.setattr(W.os, "getloadavg", lambda: (load, load, load))
    assert W.default_jobs() == jobs

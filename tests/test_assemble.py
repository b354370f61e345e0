"""netforce assemble end to end: binding with mechanics, determinism, resume, bad input."""
import time

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

import pipelines.assemble as A
from cli.main import app
from pipelines import checkpoint
from pipelines.config import loads_yaml

TWO = """
seed: 3
box: [3.0, 3.0, 3.0]
filaments: {count: 0, length: 2.0, elements: 2,
            explicit: [[[0.5, 1.0, 1.0], [2.5, 1.0, 1.0]], [[0.5, 1.1, 1.0], [2.5, 1.1, 1.0]]]}
fluid: {temperature: 0.0}
linkers: {count: 1}
assemble: {time: 0.03, dt: 0.01, checkpoint_every: 1}
"""


def run_two(tmp_path, linker_pos, **kw):
    cfg = loads_yaml(TWO)
    cfg["linkers"].update(kw)
    orig = A.Network.initial

    def initial(scene, rng):
        net = orig(scene, rng)
        net.linkers.position[0] = linker_pos
        return net

    A.Network.initial = initial
    try:
        out = A.assemble(cfg, tmp_path / "run", 0, progress=False)
    finally:
        A.Network.initial = orig
    return checkpoint.read(out, "assemble")


def test_linker_binds_singly_then_doubly_and_the_crosslink_is_born_stress_free(tmp_path):
    # a spot of filament 0 at x = 1.5 (s = 1.0); the linker 0.05 um above it, halfway to filament 1
    attrs, g = run_two(tmp_path, [1.5, 1.05, 1.0])
    assert g["linkers"]["state"][0] == 2
    assert g["crosslinks"]["reference_length"].shape == (1,)
    assert g["crosslinks"]["reference_length"][0] == pytest.approx(0.1, abs=1e-9)
    assert sorted(g["crosslinks"]["filament"][0]) == [0, 1]  # equidistant: either binds first
    # T = 0 and a stress-free linker: nothing moves
    ref = A.Network.load(tmp_path / "run" / "assembled.h5", A.parse_scene(loads_yaml(TWO)), "assemble")[0]
    U, F = ref.crosslinks.forces()
    assert np.abs(F).max() < 1e-9


def test_no_binding_outside_the_shell_or_without_k_on(tmp_path):
    _, g = run_two(tmp_path / "a", [1.5, 1.052, 1.0], free_binding="shell")
    assert g["linkers"]["state"][0] == 0
    _, g = run_two(tmp_path / "c", [1.5, 1.052, 1.0])  # the default rule, sphere: 48 nm from filament 1 binds
    assert g["linkers"]["state"][0] == 2
    _, g = run_two(tmp_path / "b", [1.5, 1.05, 1.0], k_on=0.0)
    assert g["linkers"]["state"][0] == 0


TINY = """
seed: 11
box: [2.5, 2.5, 2.5]
filaments: {count: 8, length: 2.0, elements: 2}
linkers: {count: 160}
assemble: {time: 0.06, dt: 0.01, checkpoint_every: 2}
"""


def final_state(path):
    _, g = checkpoint.read(path, "assemble")
    return g["filaments"]["node_quaternion"], g["filaments"]["node_position"], g["linkers"]["position"]


# 16 filaments x 3 elements = 720 DOFs: above linsolve.SMALL_N, where the SuperLU backends reuse
# their ordering per pattern (the path of a machine without PARDISO)
TINY_SUPERLU = TINY.replace("count: 8, length: 2.0, elements: 2", "count: 16, length: 2.0, elements: 3")


@pytest.mark.parametrize("solvers,scene", [("", TINY), ("superlu_sym,superlu", TINY_SUPERLU)],
                         ids=["auto", "superlu"])
def test_same_seed_same_result_and_resume_after_a_kill(tmp_path, monkeypatch, solvers, scene):
    monkeypatch.setenv("NETFORCE_SOLVERS", solvers)
    cfg = loads_yaml(scene)
    ref = final_state(A.assemble(cfg, tmp_path / "ref", 0, progress=False))
    again = final_state(A.assemble(cfg, tmp_path / "again", 0, progress=False))
    for a, b in zip(ref, again):
        np.testing.assert_array_equal(a, b)
    # kill after 5 kinetics steps (the partial checkpoint is at step 4), then resume
    orig, calls = A.kinetics_step, []

    def dying(*args, **kw):
        calls.append(1)
        if len(calls) == 5:
            raise KeyboardInterrupt
        return orig(*args, **kw)

    A.kinetics_step = dying
    with pytest.raises(KeyboardInterrupt):
        A.assemble(cfg, tmp_path / "killed", 0, progress=False)
    A.kinetics_step = orig
    assert (tmp_path / "killed" / A.PARTIAL).exists() and not (tmp_path / "killed" / A.OUTPUT).exists()
    assert checkpoint.read(tmp_path / "killed" / A.PARTIAL, "assemble-partial")[0]["cpu_time_s"] > 0
    with h5py.File(tmp_path / "killed" / A.PARTIAL, "r+") as f:
        f.attrs["cpu_time_s"] = 1000.0  # a mark: the resumed total must carry it over
    c = time.process_time()
    resumed = final_state(A.assemble(cfg, tmp_path / "killed", 0, progress=False))
    resume_cpu = time.process_time() - c
    for a, b in zip(ref, resumed):
        np.testing.assert_array_equal(a, b)
    # the run statistics add up over the two runs
    ra, _ = checkpoint.read(tmp_path / "ref" / A.OUTPUT, "assemble")
    ka, _ = checkpoint.read(tmp_path / "killed" / A.OUTPUT, "assemble")
    assert ka["newton_iterations"] == ra["newton_iterations"] > 0 and ka["substeps"] == ra["substeps"]
    assert ka["wall_time_s"] > 0
    # CPU seconds too: the killed run's checkpointed share (marked 1000 s) is carried over
    assert ra["cpu_time_s"] > 0 and 1000.0 < ka["cpu_time_s"] <= 1000.0 + resume_cpu
    other = final_state(A.assemble(cfg, tmp_path / "r1", 1, progress=False))
    assert not np.array_equal(other[1], ref[1])  # another realization differs


def test_bad_input_exits_2_naming_the_key_and_keeps_the_checkpoint(tmp_path):
    good = tmp_path / "good.yaml"
    good.write_text(TINY)
    runner = CliRunner()
    r = runner.invoke(app, ["assemble", str(good), "-o", str(tmp_path / "run"), "-q"])
    assert r.exit_code == 0, r.output
    before = (tmp_path / "run" / "assembled.h5").read_bytes()
    bad = tmp_path / "bad.yaml"
    bad.write_text(TINY.replace("count: 160", "count: -3"))
    r = runner.invoke(app, ["assemble", str(bad), "-o", str(tmp_path / "run"), "-q"])
    assert r.exit_code == 2
    assert "linkers.count" in r.output and "-3" in r.output
    bad.write_text(TINY.replace("dt: 0.01", "dt: fast"))
    r = runner.invoke(app, ["assemble", str(bad), "-o", str(tmp_path / "run"), "-q"])
    assert r.exit_code == 2 and "assemble.dt" in r.output
    bad.write_text(TINY.replace("dt: 0.01", "dt: 0.01, newton: quasi"))
    r = runner.invoke(app, ["assemble", str(bad), "-o", str(tmp_path / "run"), "-q"])
    assert r.exit_code == 2 and "assemble.newton" in r.output and "quasi" in r.output
    bad.write_text(TINY.replace("dt: 0.01", "dt: 0.01, reuse_factors: maybe"))
    r = runner.invoke(app, ["assemble", str(bad), "-o", str(tmp_path / "run"), "-q"])
    assert r.exit_code == 2 and "assemble.reuse_factors" in r.output and "maybe" in r.output
    bad.write_text(TINY.replace("dt: 0.01", "dt: 0.01, tol_inc: -1.0e-4"))
    r = runner.invoke(app, ["assemble", str(bad), "-o", str(tmp_path / "run"), "-q"])
    assert r.exit_code == 2 and "assemble.tol_inc" in r.output and "-0.0001" in r.output
    assert (tmp_path / "run" / "assembled.h5").read_bytes() == before

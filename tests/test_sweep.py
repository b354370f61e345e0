"""Sweeps (pipelines/sweep.py, pipelines/tasks.py): expansion, validation, shared stages, reruns, the table.

Tiny scenes (23 filaments in a 3 um box, 0.1 s of assembly, one pull direction at two levels) so
that every stage takes about a second.  "Same file" means ``h5_compare.assert_same_content``:
every dataset and attribute equal, except the write time ``created`` and measured wall times.
"""
import copy
import csv
import json
import os
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from cli.main import app
from h5_compare import assert_same_content
from pipelines import checkpoint
from pipelines.campaign import campaign, plan
from pipelines.config import ConfigError, load_yaml
from pipelines.sweep import expand

ROOT = Path(__file__).resolve().parent.parent
TINY = {"name": "tiny-sweep", "seed": 7, "box": [3.0, 3.0, 3.0],
        "filaments": {"count": 23, "length": 4.0, "elements": 4}, "linkers": {"count": 270},
        "assemble": {"time": 0.1, "dt": 0.01, "checkpoint_every": 5},
        "pull": {"levels": [1.0, 10.0], "directions": ["+t"]}, "campaign": {"realizations": 1}}
SHARED = {**TINY, "sweep": {"grid": {"equilibrate.tol": [1e-8, 1e-7], "pull.levels": [[1.0, 10.0], [2.0, 10.0]]}}}


def test_expansion_grid_times_zip():
    cfg = {**TINY, "sweep": {"grid": {"linkers.count": [100, 200], "material.E": [1e9]},
                             "zip": {"filaments.length": [2.0, 3.0], "filaments.elements": [2, 3]}}}
    pts = expand(cfg)
    assert [p.name for p in pts] == [
        f"linkers.count={n}_material.E=1e+09_filaments.length={L}_filaments.elements={e}"
        for n in (100, 200) for L, e in (("2", 2), ("3", 3))]
    p = pts[3]
    assert p.values == {"linkers.count": 200, "material.E": 1e9, "filaments.length": 3.0, "filaments.elements": 3}
    # the full resolved config: the swept values, the base's own values and the defaults
    assert p.config["linkers"]["count"] == 200 and p.config["filaments"]["length"] == 3.0
    assert p.config["material"] == {"E": 1e9, "nu": 0.3} and p.config["seed"] == 7
    assert p.config["equilibrate"]["method"] == "static" and "sweep" not in p.config
    # a deeper path keeps its siblings
    deep = expand({**TINY, "sweep": {"grid": {"linkers.material.E": [1e9]}}})[0].config["linkers"]["material"]
    assert deep == {"E": 1e9, "nu": 0.3}


@pytest.mark.parametrize("sweep, message", [
    ({"grid": {"linkers.cuont": [1]}}, "'sweep.grid.linkers.cuont': unknown parameter path 'linkers.cuont'"),
    ({"grid": {"foo": [1]}}, "'sweep.grid.foo': unknown parameter path 'foo'"),
    ({"grid": {"linkers": [1]}}, "'sweep.grid.linkers': 'linkers' is a section"),
    ({"grid": {"linkers.count": 5}}, "'sweep.grid.linkers.count': must be a non-empty list"),
    ({"grid": {"linkers.count": []}}, "'sweep.grid.linkers.count': must be a non-empty list"),
    ({"grid": {"campaign.realizations": [1, 2]}}, "'campaign' settings cannot be swept"),
    ({"zip": {"filaments.length": [2.0, 3.0], "filaments.elements": [2]}}, "'sweep.zip': lists must have equal"),
    ({"grid": {"linkers.count": [10]}, "zip": {"linkers.count": [20]}}, "'sweep.zip.linkers.count'"),
    ({"grdi": {"linkers.count": [10]}}, "'sweep.grdi' is not recognised"),
    ({"grid": {"linkers.count": [100, -5]}}, "sweep point linkers.count=-5: key 'linkers.count'"),
    ({"grid": {"pull.levels": [[1, 10], [10, 1]]}}, "sweep point pull.levels=10-1: key 'pull.levels'"),
    ({"grid": {"filaments.elements": [4, 1]}}, "sweep point filaments.elements=1: key 'filaments.elements'"),
])
def test_bad_sweeps_fail_before_any_work(tmp_path, sweep, message):
    with pytest.raises(ConfigError, match=None) as err:
        plan({**TINY, "sweep": sweep}, tmp_path / "never")
    assert message in str(err.value)
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**TINY, "sweep": sweep}))
    for cmd in (["sweep", str(bad)], ["campaign", str(bad), "-o", str(tmp_path / "never"), "-q"]):
        r = CliRunner().invoke(app, cmd)
        assert r.exit_code == 2 and message in r.output and "Traceback" not in r.output
    assert not (tmp_path / "never").exists()


def test_netforce_sweep_prints_points_and_tasks(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({**SHARED, "campaign": {"realizations": 2}}))
    r = CliRunner().invoke(app, ["sweep", str(path), "-o", str(tmp_path / "d")])
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    # 4 points x 2 realizations: 2 assemblies, 4 equilibrations, 8 pulls (one direction)
    assert lines[0].startswith("4 point(s) x 2 realization(s): 14 tasks (0 done)")
    assert sum(x.startswith("point equilibrate.tol=") for x in lines) == 4
    assert sum("[todo] assemble-" in x for x in lines) == 2 and sum("[todo] equilibrate-" in x for x in lines) == 4
    assert sum("[todo] pull-" in x for x in lines) == 8
    assert all(" needs equilibrate-" in x for x in lines if "[todo] pull-" in x)
    assert not (tmp_path / "d").exists()


def test_a_task_refuses_a_folder_it_cannot_see(tmp_path):
    """A worker without the shared campaign folder: the task stops with a message, writes nothing."""
    from pipelines.tasks import graph, run_task
    tasks, _ = graph(tmp_path / "elsewhere", [(tmp_path / "elsewhere", expand(TINY)[0].config)], 1, "run")
    with pytest.raises(ConfigError, match="does not exist on this worker"):
        run_task(tasks[0])
    assert not (tmp_path / "elsewhere").exists()


def test_lay_out_links_run_folders_to_their_stage_files(tmp_path):
    from pipelines.campaign import lay_out
    from pipelines.tasks import stage_keys
    p = plan(SHARED, tmp_path / "d")
    lay_out(p)
    run = p.folders[1] / "r000"
    keys = stage_keys(p.points[1].config)
    for kind, name in (("assemble", "assembled.h5"), ("equilibrate", "equilibrated.h5"), ("pull", "pull_+t.h5")):
        assert os.readlink(run / name) == f"../../../stages/{kind}-{keys[kind]}/r000/{name}"
    stale = run / "pull_-t.h5"  # a direction the point no longer has
    os.symlink("../../../stages/nowhere/pull_-t.h5", stale)
    lay_out(p)
    assert not stale.is_symlink() and (run / "pull_+t.h5").is_symlink()


def stage_folders(out, kind):
    return sorted((out / "stages").glob(f"{kind}-*"))


@pytest.fixture(scope="module")
def shared(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "s"
    log = []
    files = campaign(SHARED, out, jobs=2, progress=False, log=log)
    return out, log, files


def test_points_share_the_stages_their_keys_allow(shared):
    out, log, files = shared
    # equilibrate.tol x pull.levels: one assembly, two equilibrations, four pulls
    assert [len(stage_folders(out, k)) for k in ("assemble", "equilibrate", "pull")] == [1, 2, 4]
    assert sorted(t[0] for t in log) == ["assemble", "equilibrate", "equilibrate"] + ["pull"] * 4
    manifest = json.loads((out / "sweep.json").read_text())
    assert len(manifest["points"]) == 4 and len(files) == 4
    run = {p["name"]: out / p["folder"] / "r000" for p in manifest["points"]}
    assembled = {os.path.realpath(d / "assembled.h5") for d in run.values()}
    assert assembled == {str(stage_folders(out, "assemble")[0] / "r000" / "assembled.h5")}
    eq = {n: os.path.realpath(d / "equilibrated.h5") for n, d in run.items()}
    assert eq["equilibrate.tol=1e-08_pull.levels=1-10"] == eq["equilibrate.tol=1e-08_pull.levels=2-10"]
    assert eq["equilibrate.tol=1e-08_pull.levels=1-10"] != eq["equilibrate.tol=1e-07_pull.levels=1-10"]
    assert len({os.path.realpath(d / "pull_+t.h5") for d in run.values()}) == 4
    for f in files:
        assert checkpoint.is_complete(f, "pull")
    # each point folder holds its full resolved config
    cfg = yaml.safe_load((out / manifest["points"][3]["folder"] / "config.yaml").read_text())
    assert cfg["equilibrate"]["tol"] == 1e-7 and cfg["pull"]["levels"] == [2.0, 10.0] and "sweep" not in cfg
    # netforce sweep on the finished folder: every task done
    path = out.parent / "s.yaml"
    path.write_text(yaml.safe_dump(SHARED))
    r = CliRunner().invoke(app, ["sweep", str(path), "-o", str(out)])
    assert r.exit_code == 0 and "7 tasks (7 done)" in r.output and "[todo]" not in r.output


def test_a_shared_result_is_what_a_fresh_run_writes(shared, tmp_path):
    """The last point run alone, as a campaign without a sweep: the same files as the shared ones."""
    out, _, _ = shared
    point = expand(SHARED)[3]
    alone = tmp_path / "alone"
    campaign(point.config, alone, jobs=1, progress=False)
    run = out / "points" / point.name / "r000"
    for name in ("assembled.h5", "equilibrated.h5", "pull_+t.h5"):
        assert_same_content(run / name, alone / "r000" / name)


def mtimes(out):
    return {p: p.stat().st_mtime_ns for p in (out / "stages").rglob("*.h5") if not p.is_symlink()}


def test_rerun_with_changed_keys_redoes_only_what_is_downstream(shared, capsys):
    out, _, _ = shared
    before = mtimes(out)
    cfg = copy.deepcopy(SHARED)
    cfg["sweep"]["grid"]["pull.levels"] = [[1.0, 10.0], [3.0, 10.0]]  # a new pull key
    log = []
    campaign(cfg, out, jobs=2, progress=True, log=log)
    assert sorted(t[0] for t in log) == ["pull", "pull"]
    shown = capsys.readouterr().err
    assert "campaign 0/2 done, 0 running, 0 failed,   0.0%" in shown and "2 running" in shown
    assert "campaign 2/2 done, 0 running, 0 failed, 100.0%" in shown and "eta 0s" in shown
    cfg["sweep"]["grid"]["equilibrate.tol"] = [1e-8, 1e-6]  # a new equilibration key: it and its pulls
    log = []
    campaign(cfg, out, jobs=2, progress=False, log=log)
    assert sorted(t[0] for t in log) == ["equilibrate", "pull", "pull"]
    after = mtimes(out)
    assert {p: after[p] for p in before} == before  # nothing that existed was rewritten
    assert len(json.loads((out / "sweep.json").read_text())["points"]) == 4
    assert "equilibrate.tol=1e-06_pull.levels=3-10" in {p.name for p in (out / "points").iterdir()}


def test_shipped_sweep_runs_end_to_end_and_aggregates(tmp_path):
    """configs/sweeps/linker_count.yaml (4 linker counts x 2 realizations) on a tiny box (0.05 s of
    assembly), then analyze."""
    cfg = load_yaml(ROOT / "configs" / "sweeps" / "linker_count.yaml")
    counts = cfg["sweep"]["grid"]["linkers.count"]
    assert len(counts) == 4 and cfg["campaign"]["realizations"] == 2
    cfg.update(box=[3.0, 3.0, 3.0], filaments={**cfg["filaments"], "count": 23},
               assemble={**cfg["assemble"], "time": 0.05, "checkpoint_every": 5}, pull=TINY["pull"])
    path = tmp_path / "tiny_linker_count.yaml"
    path.write_text(yaml.safe_dump(cfg))
    out = tmp_path / "lc"
    r = CliRunner().invoke(app, ["campaign", str(path), "-o", str(out), "-j", "2", "-q"])
    assert r.exit_code == 0, r.output
    assert "8 pull files" in r.output
    r = CliRunner().invoke(app, ["analyze", str(out)])
    assert r.exit_code == 0, r.output
    table = json.loads((out / "sweep_table.json").read_text())
    assert table["parameters"] == ["linkers.count"]
    rows = table["rows"]
    assert [row["linkers.count"] for row in rows] == counts and {row["n_realizations"] for row in rows} == {2}
    with open(out / "sweep_table.csv") as f:
        assert [int(row["linkers.count"]) for row in csv.DictReader(f)] == counts
    # the table's crosslink counts: mean and spread of the two equilibrated networks of each point
    for row in rows:
        n = []
        for rr in ("r000", "r001"):
            _, g = checkpoint.read(out / "points" / row["point"] / rr / "equilibrated.h5", "equilibrate")
            n.append(len(g["crosslinks"]["reference_length"]))
        assert row["n_crosslinks_mean"] == pytest.approx(np.mean(n)) and row["n_crosslinks_std"] == pytest.approx(
            np.std(n, ddof=1))
        assert row["k_low_axial_mean"] is not None and row["k_low_axial_mean"] > 0
    for q in table["quantities"]:
        assert (out / "figures" / f"sweep_{q}.png").stat().st_size > 0

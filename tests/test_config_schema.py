"""The config schema (pipelines/schema.py): two tiers, old key locations, the generated docs, the
`netforce config` commands, sweeps over numerics paths and layout-independent task keys."""
import copy
import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings, strategies as st
from typer.testing import CliRunner

from cli.main import app
from pipelines import schema
from pipelines.campaign import QUICK_SCENE
from pipelines.config import ConfigError, load_yaml
from pipelines.equilibrate import scene_of
from pipelines.scene import DEFAULTS, merged, parse_scene, stage_overrides
from pipelines.sweep import expand
from pipelines.tasks import stage_keys

ROOT = Path(__file__).resolve().parents[1]
TINY = load_yaml(ROOT / "configs" / "tiny.yaml")
SHIPPED = sorted((ROOT / "configs").glob("*.yaml")) + sorted((ROOT / "configs" / "sweeps").glob("*.yaml")) + \
    sorted((ROOT / "benchmarks" / "scenes").glob("*.yaml"))
FORMAT0 = ROOT / "tests" / "data" / "format0"


def old_and_new():
    """The tiny scene with three numerics keys, written at their old places and under numerics."""
    old = {**copy.deepcopy(TINY), "pull": {"levels": [1.0, 5.0], "max_cuts": 7, "newton": "ordinary"},
           "equilibrate": {"refine": 1, "tol": 1.0e-7}}
    new = {**copy.deepcopy(TINY), "pull": {"levels": [1.0, 5.0]}, "equilibrate": {"refine": 1},
           "numerics": {"pull": {"max_cuts": 7, "newton": "ordinary"}, "equilibrate": {"tol": 1.0e-7}}}
    return old, new


def test_old_locations_resolve_as_the_new_ones_with_a_warning_naming_the_new_key():
    old, new = old_and_new()
    with pytest.warns(schema.DeprecatedKey) as record:
        a = merged(old)
    moved = sorted(str(w.message) for w in record)
    assert moved == sorted(f"key {o!r} moved to {'numerics.' + o!r} (read from the old place)"
                           for o in ("pull.max_cuts", "pull.newton", "equilibrate.tol"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        b = merged(new)
    assert a == b
    assert a["pull"]["max_cuts"] == 7 and a["equilibrate"]["tol"] == 1.0e-7 and a["pull"]["newton"] == "ordinary"
    scene = parse_scene(new)
    assert scene.pull["max_cuts"] == 7 and scene.equilibrate["tol"] == 1.0e-7 and scene.pull["newton"] == "ordinary"


def test_task_keys_do_not_depend_on_the_layout():
    old, new = old_and_new()
    with pytest.warns(schema.DeprecatedKey):
        ka = stage_keys(expand(old)[0].config)
    kb = stage_keys(expand(new)[0].config)
    assert ka == kb
    changed = copy.deepcopy(new)
    changed["numerics"]["pull"]["max_cuts"] = 8
    kc = stage_keys(expand(changed)[0].config)
    assert kc["equilibrate"] == kb["equilibrate"] and kc["pull"] != kb["pull"]  # a pull setting keys the pull only


def test_resolved_configs_and_checkpoints_load_silently():
    attrs_yaml = __import__("h5py").File(FORMAT0 / "equilibrated.h5")["/"].attrs["config_yaml"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert merged(DEFAULTS) == DEFAULTS
        assert merged(merged(old_and_new()[1])) == merged(old_and_new()[1])
        parse_scene(yaml.safe_load(attrs_yaml))


def test_stage_override_with_numerics_is_laid_over_the_stored_scene():
    assert stage_overrides({"numerics": {"pull": {"max_cuts": 3}}, "pull": {"levels": [1.0]}}) == \
        {"pull": {"levels": [1.0], "max_cuts": 3}}
    scene = scene_of(FORMAT0 / "equilibrated.h5", {"numerics": {"pull": {"max_cuts": 3}}})
    assert scene.pull["max_cuts"] == 3 and scene.pull["levels"] == [1.0, 5.0]
    with pytest.raises(ConfigError, match=r"'numerics\.pull\.max_iter': must be >= 1, got 0"):
        scene_of(FORMAT0 / "equilibrated.h5", {"numerics": {"pull": {"max_iter": 0}}})
    for bad, words in (({"pul": {}}, "'numerics.pul' is not recognised"), ({"pull": 3}, "'numerics.pull': must be a mapping"),
                       ({"pull": {"foo": 1}}, "'numerics.pull.foo' is not recognised")):
        with pytest.raises(ConfigError, match=words):
            scene_of(FORMAT0 / "equilibrated.h5", {"numerics": bad})
    with pytest.raises(ConfigError, match="'pull.max_cuts': moved to 'numerics.pull.max_cuts', which is also given"):
        stage_overrides({"pull": {"max_cuts": 2}, "numerics": {"pull": {"max_cuts": 3}}})


@pytest.mark.parametrize("cfg, words", [
    ({"numerics": {"pull": {"max_cuts": -1}}}, ["'numerics.pull.max_cuts'", ">= 0", "-1"]),
    ({"pull": {"max_cuts": -1}}, ["'pull.max_cuts' (now 'numerics.pull.max_cuts')", "-1"]),
    ({"numerics": {"pull": {"foo": 1}}}, ["'numerics.pull.foo' is not recognised", "max_cuts"]),
    ({"numerics": {"pul": {}}}, ["'numerics.pul' is not recognised"]),
    ({"pull": {"foo": 1}}, ["'pull.foo' is not recognised", "numerics.pull"]),
    ({"numerics": 3}, ["'numerics'", "mapping", "3"]),
    ({"numerics": 3, "pull": {"max_cuts": 1}}, ["'numerics'", "mapping", "3"]),
    ({"numerics": {"pull": [1]}, "pull": {"max_cuts": 1}}, ["'numerics.pull'", "mapping", "[1]"]),
    ({"pull": {"max_cuts": 2}, "numerics": {"pull": {"max_cuts": 3}}}, ["'pull.max_cuts'", "also given"]),
    ({"numerics": {"assemble": {"newton": "quasi"}}}, ["'numerics.assemble.newton'", "'quasi'", "'mixed'"]),
    ({"linkers": {"free_binding": "ball"}}, ["'linkers.free_binding'", "'ball'", "'sphere'"]),
])
def test_errors_name_the_key_as_written_and_the_value(cfg, words):
    with pytest.raises(ConfigError) as err:
        parse_scene({**TINY, **cfg})
    msg = str(err.value)
    assert "\n" not in msg and all(w in msg for w in words), msg


def test_shipped_scenes_use_the_defaults_of_the_numerics_tier_and_of_free_binding():
    """Defaults are what the shipped scenes use: none of the user's scenes (configs/, the built-in
    quick scene) sets a numerics key (benchmark scenes may: they compare settings), and every one
    binds by the default rule (free_binding: sphere, configs/paper.yaml says why)."""
    assert DEFAULTS["linkers"]["free_binding"] == "sphere"
    for cfg in [load_yaml(p) for p in SHIPPED if "benchmarks" not in p.parts] + [QUICK_SCENE]:
        assert "numerics" not in cfg
        for stage in schema.STAGES:
            assert not set(cfg.get(stage) or {}) & set(schema.numerics_keys(stage)), (cfg.get("name"), stage)
        assert merged({k: v for k, v in cfg.items() if k != "sweep"})["linkers"]["free_binding"] == "sphere"


def test_every_key_is_documented_once():
    rows = schema.rows()
    paths = [r[0] for r in rows]
    assert len(paths) == len(set(paths)) and all(r[5] for r in rows)
    assert {r[4] for r in rows} == {"scene", "numerics"}
    for stage in schema.STAGES:  # every old location has its numerics key, and the stage form holds both tiers
        assert set(schema.LEGACY[stage]) <= set(schema.numerics_keys(stage))
        assert set(DEFAULTS[stage]) == {p.split(".")[-1] for p in paths
                                        if p.startswith(f"{stage}.") or p.startswith(f"numerics.{stage}.")}


def test_committed_docs_are_the_generated_schema():
    assert (ROOT / "docs" / "config.md").read_text() == schema.markdown(), \
        "docs/config.md is stale: python -m pipelines.schema --markdown > docs/config.md"
    res = CliRunner().invoke(app, ["config", "schema"])
    assert res.exit_code == 0 and res.stdout.strip() == schema.markdown().strip()


def test_config_show_prints_the_resolved_config(tmp_path):
    old, new = old_and_new()
    shown = {}
    for name, cfg in (("old", old), ("new", new)):
        (tmp_path / f"{name}.yaml").write_text(yaml.safe_dump(cfg))
        res = CliRunner().invoke(app, ["config", "show", str(tmp_path / f"{name}.yaml")])
        assert res.exit_code == 0, res.output
        shown[name] = yaml.safe_load(res.stdout)
    assert shown["old"] == shown["new"]
    s = shown["new"]
    assert s["numerics"]["pull"]["max_cuts"] == 7 and "max_cuts" not in s["pull"]
    assert s["numerics"]["assemble"]["tol_res"] == DEFAULTS["assemble"]["tol_res"]  # defaults filled in
    assert s["linkers"]["count"] == TINY["linkers"]["count"] and s["name"] == "tiny"
    assert merged(s) == merged(new)  # the shown config is a config of the same scene


def test_config_show_bad_key_exits_2_with_one_line(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("numerics: {equilibrate: {growth: 0.5}}\n")
    res = CliRunner().invoke(app, ["config", "show", str(p)])
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "'numerics.equilibrate.growth'" in lines[0] and "0.5" in lines[0], res.stderr


def test_the_cli_warns_in_one_line(tmp_path):
    p = tmp_path / "old.yaml"
    p.write_text("pull: {max_cuts: 5}\n")
    res = subprocess.run([sys.executable, "-m", "cli.main", "config", "show", str(p)], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stderr.strip().splitlines() == [
        "warning: key 'pull.max_cuts' moved to 'numerics.pull.max_cuts' (read from the old place)"]
    assert yaml.safe_load(res.stdout)["numerics"]["pull"]["max_cuts"] == 5


def test_sweep_over_a_numerics_key_and_over_its_old_path():
    base = {**copy.deepcopy(TINY), "pull": {"levels": [1.0]}}
    pts = expand({**base, "sweep": {"grid": {"numerics.pull.max_cuts": [4, 8]}}})
    assert [p.name for p in pts] == ["numerics.pull.max_cuts=4", "numerics.pull.max_cuts=8"]
    assert [p.config["pull"]["max_cuts"] for p in pts] == [4, 8]
    keys = [stage_keys(p.config) for p in pts]
    assert keys[0]["equilibrate"] == keys[1]["equilibrate"] and keys[0]["pull"] != keys[1]["pull"]
    with pytest.warns(schema.DeprecatedKey, match="numerics.pull.max_cuts"):
        old = expand({**base, "sweep": {"grid": {"pull.max_cuts": [4, 8]}}})
    assert [stage_keys(p.config) for p in old] == keys
    with pytest.raises(ConfigError, match=r"sweep point numerics\.pull\.max_cuts=-1: key 'numerics\.pull\.max_cuts'"):
        expand({**base, "sweep": {"grid": {"numerics.pull.max_cuts": [-1]}}})
    with pytest.raises(ConfigError, match=r"'sweep\.grid\.numerics\.pull\.nope'.*unknown parameter path"):
        expand({**base, "sweep": {"grid": {"numerics.pull.nope": [1]}}})


LEAF_PATHS = [r[0] for r in schema.rows() if not r[0].startswith("central_filament.")]
bad_values = st.one_of(st.just(math.nan), st.just(math.inf), st.just(0), st.just(-1), st.just(-0.5), st.just(10**30),
                       st.text(max_size=6), st.booleans(), st.none(), st.lists(st.integers(), max_size=3),
                       st.dictionaries(st.text(max_size=3), st.integers(), max_size=1))


@settings(max_examples=150, deadline=None)
@given(st.sampled_from(LEAF_PATHS), bad_values)
def test_a_bad_value_at_any_schema_path_is_refused_naming_it(path, value):
    """The schema's layout (numerics paths included): a config validates or its ConfigError names the
    key (numerics keys have no checks between keys: their full path)."""
    cfg = copy.deepcopy({**TINY, "pull": {"levels": [1.0, 5.0], "directions": ["+t"]}})
    *head, last = path.split(".")
    node = cfg
    for seg in head:
        node = node.setdefault(seg, {})
    node[last] = value
    try:
        parse_scene(cfg)
    except ConfigError as err:
        msg = str(err)
        assert "\n" not in msg and (path if path.startswith("numerics.") else head[0] if head else path) in msg, \
            (path, value, msg)


def test_config_show_of_a_sweep_keeps_its_block_and_checks_its_paths(tmp_path):
    p = tmp_path / "sweep.yaml"
    res = CliRunner().invoke(app, ["config", "show", str(ROOT / "configs" / "sweeps" / "linker_count.yaml")])
    assert res.exit_code == 0 and yaml.safe_load(res.stdout)["sweep"] == {"grid": {"linkers.count": [320, 640, 960, 1280]}}
    p.write_text(yaml.safe_dump({**TINY, "sweep": {"grid": {"numerics.pull.max_cutz": [1]}}}))
    res = CliRunner().invoke(app, ["config", "show", str(p)])
    assert res.exit_code == 2 and "numerics.pull.max_cutz" in res.stderr, res.output


def test_default_levels_follow_the_protocol():
    """levels: null records the static protocol's 21 levels, and every time step of the dynamic
    ramp to 100 pN (the paper's data points: F = 100 pN * t / ramp_time at t = dt, 2 dt, ...)."""
    static = parse_scene(merged(copy.deepcopy(TINY))).pull["levels"]
    assert static[:2] == [0.5, 1] and static[-2:] == [90, 100] and len(static) == 21
    dyn = parse_scene(merged({**copy.deepcopy(TINY), "pull": {"mode": "dynamic", "ramp_time": 0.5, "dt": 0.02}}))
    np.testing.assert_allclose(dyn.pull["levels"], 100.0 * np.arange(1, 26) / 25, rtol=0, atol=1e-12)
    given_levels = parse_scene(merged({**copy.deepcopy(TINY), "pull": {"mode": "dynamic", "levels": [1.0, 2.0]}}))
    assert given_levels.pull["levels"] == [1.0, 2.0]


def test_campaign_protocol_switch(tmp_path):
    """``netforce campaign --protocol`` sets the scene's protocol: the paper scene runs the paper's
    protocol by default and the quasi-static one with the switch (the same assembly tasks); a
    bad value exits 2 naming the key, and no campaign directory is made."""
    from pipelines.campaign import with_protocol
    from pipelines.tasks import stage_configs, stage_keys
    paper = load_yaml(ROOT / "configs" / "paper.yaml")
    runs = {}
    for name, cfg in (("paper", paper), ("quasi-static", with_protocol(paper, "quasi-static"))):
        resolved = merged(cfg)
        runs[name] = (stage_configs(resolved), stage_keys(resolved))
    assert runs["paper"][0]["equilibrate"]["equilibrate"]["method"] == "damped"
    assert runs["paper"][0]["pull"]["pull"]["mode"] == "dynamic"
    assert runs["quasi-static"][0]["equilibrate"]["equilibrate"]["method"] == "static"
    assert runs["quasi-static"][0]["pull"]["pull"]["mode"] == "static"
    assert runs["paper"][1]["assemble"] == runs["quasi-static"][1]["assemble"]
    assert runs["paper"][1]["equilibrate"] != runs["quasi-static"][1]["equilibrate"]
    res = CliRunner().invoke(app, ["campaign", str(ROOT / "configs" / "tiny.yaml"), "--protocol", "slow",
                                   "-o", str(tmp_path / "c")])
    assert res.exit_code == 2 and "'protocol'" in res.output and "slow" in res.output
    assert not (tmp_path / "c").exists()

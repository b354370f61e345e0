"""Bad input never tracebacks: generated bad configs and damaged checkpoints.

Configs (hypothesis): the tiny scene with one key replaced by a value of a wrong type, a negative,
zero, NaN or infinite number, an empty or huge list, a mapping where a value belongs (or the
reverse), an unknown key added or a key removed, and YAML that does not parse.  Every config
either validates or raises ``ConfigError`` naming the key; the CLI then exits 2 with one line that
names the key (and the value, when short), and writes nothing.

Checkpoints (the format-0 fixture files of ``tests/data/format0``): truncated, of another stage,
of another scene, with a dataset missing: each refused with exit 2 and a one-line message, every
file in the run directory byte-for-byte as before.
"""
import copy
import math
import shutil
import tempfile
from pathlib import Path

import h5py
import pytest
import yaml
from hypothesis import HealthCheck, given, settings, strategies as st
from typer.testing import CliRunner

from cli.main import app
from pipelines.config import ConfigError, load_yaml
from pipelines.scene import DEFAULTS, parse_scene

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data" / "format0"
BASE = {**load_yaml(ROOT / "configs" / "tiny.yaml"), "pull": {"levels": [1.0, 5.0], "directions": ["+t"]}}
LEAVES = [(k,) for k, v in DEFAULTS.items() if not isinstance(v, dict)] + \
         [(k, j) for k, v in DEFAULTS.items() if isinstance(v, dict) for j in v]
SECTIONS = [k for k, v in DEFAULTS.items() if isinstance(v, dict)]

numbers = st.one_of(st.just(math.nan), st.just(math.inf), st.just(-math.inf), st.just(0), st.just(0.0),
                    st.integers(-10**12, -1), st.floats(-1e300, -1e-300), st.just(10**30))
bad_values = st.one_of(numbers, st.text(max_size=12), st.booleans(), st.none(),
                       st.lists(st.integers(), max_size=0), st.lists(st.floats(allow_nan=True), max_size=5),
                       st.just(list(range(5000))), st.dictionaries(st.text(max_size=5), st.integers(), max_size=2),
                       st.just([[1, 2, 3], [4, 5]]))
SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def mutated(draw):
    """(config, key path named by the mutation or None, value or None)."""
    cfg = copy.deepcopy(BASE)
    kind = draw(st.sampled_from(["value", "value", "value", "unknown", "missing", "section"]))
    if kind == "value":
        path, v = draw(st.sampled_from(LEAVES)), draw(bad_values)
        (cfg.setdefault(path[0], {}).__setitem__(path[1], v) if len(path) == 2 else cfg.__setitem__(path[0], v))
        return cfg, ".".join(path), v
    if kind == "unknown":
        where = draw(st.sampled_from([None] + SECTIONS))
        name = "x" + draw(st.text("abcdefgh_", min_size=1, max_size=8))
        (cfg.setdefault(where, {}) if where else cfg)[name] = 1
        return cfg, f"{where}.{name}" if where else name, None
    if kind == "section":
        sec, v = draw(st.sampled_from(SECTIONS)), draw(st.one_of(st.integers(), st.text(max_size=5), st.lists(st.integers())))
        cfg[sec] = v
        return cfg, sec, v
    path = draw(st.sampled_from([(k,) for k in BASE] + [(k, j) for k in BASE if isinstance(BASE[k], dict) for j in BASE[k]]))
    (cfg[path[0]].pop(path[1]) if len(path) == 2 else cfg.pop(path[0]))
    return cfg, None, None


def check_refused_by_cli(text, key, value):
    """``netforce assemble`` on YAML ``text``: exit 2, one line naming ``key``, nothing written."""
    with tempfile.TemporaryDirectory() as d:
        cfg, out = Path(d) / "scene.yaml", Path(d) / "run"
        cfg.write_bytes(text if isinstance(text, bytes) else text.encode())
        res = CliRunner().invoke(app, ["assemble", str(cfg), "-o", str(out), "-q"])
        assert res.exit_code == 2, (res.exit_code, res.output, res.exception)
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
        if key is not None:
            assert key.split(".")[0] in lines[0], (key, lines[0])
        if value is not None and len(repr(value)) < 40 and not isinstance(value, (dict, list)):
            # a number is named as the schema reads it: an integer given for a float key as a float
            numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
            named = {repr(value), str(value)} | ({repr(float(value))} if numeric else set())
            assert any(v in lines[0] for v in named), (value, lines[0])
        assert not out.exists()
        return lines[0]


def test_an_integer_for_a_float_key_is_named_as_read():
    """An integer too large for the filament length (hypothesis found 10**30): refused, the
    message naming it as the schema reads it, a float (1e+30)."""
    cfg = copy.deepcopy(BASE)
    cfg["filaments"]["length"] = 10 ** 30
    assert "1e+30" in check_refused_by_cli(yaml.safe_dump(cfg), "filaments.length", 10 ** 30)


@SETTINGS
@given(mutated())
def test_generated_bad_configs_are_refused_with_the_key(case):
    cfg, key, value = case
    try:
        parse_scene(cfg)
    except ConfigError as err:
        msg = str(err)
        assert "\n" not in msg
        if key is not None:
            assert key.split(".")[0] in msg, (key, msg)
        check_refused_by_cli(yaml.safe_dump(cfg), key, value)


@settings(max_examples=60, deadline=None)
@given(st.one_of(st.text(max_size=60), st.binary(max_size=60)))
def test_arbitrary_text_never_tracebacks(text):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "scene.yaml"
        p.write_bytes(text if isinstance(text, bytes) else text.encode())
        try:
            parse_scene(load_yaml(p))
            return  # a valid scene (an empty mapping is the paper's defaults)
        except ConfigError:
            pass
    check_refused_by_cli(text, None, None)


@pytest.mark.parametrize("text", ["box: [1, 2", "filaments: {count: 3", ": :", "\t- x", "- 1\n- 2\n", "'"])
def test_unparsable_yaml(text):
    line = check_refused_by_cli(text, None, None)
    assert "scene.yaml" in line


# --- damaged checkpoints ----------------------------------------------------------------------

def snapshot(d):
    return {p.name: p.read_bytes() for p in Path(d).iterdir()}


def refused(args, d, *words):
    before = snapshot(d)
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 2, (res.output, res.exception)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and all(w in lines[0] for w in words), res.stderr
    assert snapshot(d) == before  # nothing written, nothing overwritten


@pytest.fixture
def run(tmp_path):
    for f in ("assembled.h5", "equilibrated.h5", "pull_+t.h5"):
        shutil.copy(DATA / f, tmp_path / f)
    return tmp_path


def test_truncated_checkpoint_is_refused(run):
    data = (run / "assembled.h5").read_bytes()
    (run / "assembled.h5").write_bytes(data[:len(data) // 2])
    (run / "equilibrated.h5").unlink()
    refused(["equilibrate", str(run), "-q"], run, "assembled.h5")


def test_checkpoint_of_another_stage_is_refused(run):
    shutil.copy(run / "pull_+t.h5", run / "assembled.h5")
    (run / "equilibrated.h5").unlink()
    refused(["equilibrate", str(run), "-q"], run, "assembled.h5")
    shutil.copy(run / "pull_+t.h5", run / "equilibrated.h5")
    (run / "pull_+t.h5").unlink()
    refused(["pull", str(run), "-d", "+t", "-q"], run, "equilibrated.h5")


def test_checkpoint_with_a_missing_dataset_is_refused(run):
    with h5py.File(run / "equilibrated.h5", "a") as f:
        del f["filaments/node_tangent"]
    (run / "pull_+t.h5").unlink()
    refused(["pull", str(run), "-d", "+t", "-q"], run, "filaments/node_tangent")


def test_checkpoint_of_another_scene_is_refused(run):
    # the fixture's network is of a 0.3 s assembly; configs/tiny.yaml assembles 0.8 s
    refused(["assemble", str(ROOT / "configs" / "tiny.yaml"), "-o", str(run), "-q"], run,
            "another scene", "assemble.time")

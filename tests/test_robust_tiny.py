"""configs/tiny.yaml is a small real network: one connected component, tens of crosslinks.

The smoke runs that use the tiny scene pull a network, not a loose set of filaments: every filament
is joined to every other through crosslinks (``pipelines.pull_setup.filament_components``), the scene
binds by the paper scene's rule (``free_binding: sphere``, as ``configs/paper.yaml``).
"""
from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from cli.main import app
from pipelines.config import load_yaml
from pipelines.network.state import Network
from pipelines.pull_setup import filament_components
from pipelines.scene import parse_scene

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "configs" / "tiny.yaml"


def test_tiny_uses_the_paper_binding_rule():
    tiny, paper = load_yaml(TINY), load_yaml(ROOT / "configs" / "paper.yaml")
    assert tiny["linkers"]["free_binding"] == paper["linkers"]["free_binding"] == "sphere"


def test_tiny_scene_is_one_connected_network(tmp_path):
    res = CliRunner().invoke(app, ["assemble", str(TINY), "-o", str(tmp_path), "-q"])
    assert res.exit_code == 0, res.output
    net, _, _ = Network.load(tmp_path / "assembled.h5", parse_scene(load_yaml(TINY)), "assemble")
    assert net.crosslinks.n >= 20
    comp = filament_components(net)
    assert len(comp) == 23 and len(np.unique(comp)) == 1

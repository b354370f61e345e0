"""The assembled paper-scale network the micro-benchmarks time their kernels on."""
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT / "runs" / "paper" / "r000" / "assembled.h5"


def load_problem(checkpoint):
    """(network, BrownianProblem) of an ``assembled.h5``; a clear exit if it does not exist."""
    if not Path(checkpoint).exists():
        raise SystemExit(f"checkpoint {str(checkpoint)!r} not found: run "
                         "`netforce assemble configs/paper.yaml -o runs/paper/r000` first")
    sys.path.insert(0, str(ROOT))
    from pipelines import checkpoint as ck
    from pipelines.assemble import brownian_problem
    from pipelines.config import loads_yaml
    from pipelines.network.state import Network
    from pipelines.scene import parse_scene

    attrs, _ = ck.read(checkpoint, "assemble")
    net, _, _ = Network.load(checkpoint, parse_scene(loads_yaml(attrs["config_yaml"])), "assemble")
    return net, brownian_problem(net)

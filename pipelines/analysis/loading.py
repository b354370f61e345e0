"""Read a campaign directory: realization run dirs ``DIR/rNNN/`` with ``pull_<direction>.h5`` files.

``DIR`` may also be a single run directory holding pull files directly.  Every pull file is read
once into a ``Pull`` (arrays in memory: fine up to paper scale, ~60 pulls of a few MB each).
"""
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from pipelines import checkpoint
from pipelines.config import ConfigError

AXIAL_DIRECTIONS = ("+t", "-t")


def is_axial(direction):
    """Axial pull: along the filament tangent (``+t``/``-t``); otherwise transverse."""
    return str(direction) in AXIAL_DIRECTIONS


@dataclass
class Pull:
    """One pull experiment (``pull_<direction>.h5``)."""
    path: Path
    run: str                     # run directory name (realization), e.g. "r000"
    direction: str
    attrs: dict
    levels: dict                 # group "levels"
    reference: dict              # group "reference"
    network: dict                # groups "box", "filaments", "crosslinks"
    config: dict = field(default_factory=dict)
    measure: str = "assembly"    # element measure of the per-element quantities (analysis/measure.py)
    _sum: object = field(default=None, repr=False)

    @property
    def axial(self):
        return is_axial(self.direction)

    @property
    def force(self):
        return np.asarray(self.levels["force_pN"], float)

    @property
    def force_direction(self):
        return np.asarray(self.attrs["force_direction"], float)

    @property
    def load_filament(self):
        return int(self.attrs["load_filament"])

    @property
    def load_s(self):
        return float(self.attrs["load_s"])

    @property
    def box(self):
        return np.asarray(self.network["box"]["edges"], float)

    def level(self, force, rtol=1e-6):
        """Index of the recorded level at ``force`` pN, or None if that force was not recorded."""
        F = self.force
        i = int(np.argmin(np.abs(F - force)))
        return i if abs(F[i] - force) <= rtol * max(abs(force), 1e-12) else None

    def element_length(self):
        return np.asarray(self.network["filaments"]["element_length"], float)

    def element_filament(self):
        return np.asarray(self.network["filaments"]["element_filament"], int)

    def summing_matrix(self):
        """(n_measure, ne) sparse matrix summing solved elements onto the measure's (identity: solved)."""
        if self._sum is None:
            import scipy.sparse as sp
            from pipelines.analysis import measure as ms
            ne = len(self.element_length())
            if self.measure == "solved":
                self._sum = sp.identity(ne, format="csr")
            else:
                n = np.asarray(self.network["filaments"]["elements_per_filament"], np.int64)
                self._sum = ms.summing_matrix(self.element_filament(), self.element_length(),
                                              ms.assembly_counts(self.config, len(n)))
        return self._sum

    def measure_length(self):
        """Length of each measure element (um)."""
        return self.summing_matrix() @ self.element_length()

    def measured_sum(self, values):
        """Per-element ``values`` (..., ne) summed onto the measure elements (..., n_measure)."""
        return (self.summing_matrix() @ np.asarray(values, float).T).T

    def measured_mean(self, values):
        """Length-weighted mean of per-element ``values`` (..., ne) over each measure element."""
        return self.measured_sum(np.asarray(values, float) * self.element_length()) / self.measure_length()


@dataclass
class Campaign:
    root: Path
    runs: list                   # run directory paths
    pulls: list                  # Pull records, sorted by (run, direction)
    networks: dict               # run name -> {"box", "filaments", "crosslinks"} (equilibrated network)
    config: dict                 # scene config of the first pull (config_yaml)

    @property
    def elongated(self):
        """The elongated scene (a central filament, ``central_filament`` in the config)."""
        return bool(self.config.get("central_filament"))

    def by_run(self):
        out = {}
        for p in self.pulls:
            out.setdefault(p.run, []).append(p)
        return out


def run_dirs(root):
    """Realization run directories of a campaign (``rNNN``), or [root] if root holds pull files."""
    root = Path(root)
    if not root.is_dir():
        raise ConfigError(f"campaign directory {str(root)!r} does not exist")
    dirs = sorted(d for d in root.iterdir() if d.is_dir() and d.name.startswith("r") and d.name[1:].isdigit())
    if not dirs and list(root.glob("pull_*.h5")):
        dirs = [root]
    return dirs


NETWORK_GROUPS = ("box", "filaments", "crosslinks")


def _check_measure(measure):
    from pipelines.analysis.measure import MEASURES
    if measure not in MEASURES:
        raise ConfigError(f"element measure {measure!r}: must be one of {list(MEASURES)}")


def _complete(path, stage):
    """``checkpoint.read(path, stage)``, or None if the file is not a complete checkpoint of it
    (one read: ``checkpoint.is_complete`` reads the whole file too)."""
    try:
        return checkpoint.read(path, stage)
    except ConfigError:
        return None


def read_pull(path, run=None, measure="assembly", content=None):
    """The ``Pull`` of a pull file; ``content``: its ``checkpoint.read`` if already read."""
    _check_measure(measure)
    attrs, g = content if content is not None else checkpoint.read(path, "pull")
    cfg = yaml.safe_load(attrs.get("config_yaml", "")) or {}
    return Pull(path=Path(path), run=run or Path(path).parent.name, direction=str(attrs["direction"]),
                attrs=attrs, levels=g["levels"], reference=g["reference"],
                network={k: g[k] for k in NETWORK_GROUPS}, config=cfg, measure=measure)


def load_campaign(root, measure="assembly"):
    """All complete pull files under ``root`` (ConfigError if there are none); per-element
    quantities read on the element ``measure`` (``pipelines/analysis/measure.py``)."""
    from pipelines.scene import DIRECTIONS
    _check_measure(measure)
    root = Path(root)
    runs, pulls, nets = [], [], {}
    order = {d: i for i, d in enumerate(DIRECTIONS)}
    for d in run_dirs(root):
        files = sorted(d.glob("pull_*.h5"), key=lambda p: order.get(p.stem[5:], 99))
        content = [(f, _complete(f, "pull")) for f in files]
        ps = [read_pull(f, d.name, measure, c) for f, c in content if c is not None]
        if not ps:
            continue
        runs.append(d)
        pulls += ps
        eq = _complete(d / "equilibrated.h5", "equilibrate")
        if eq is not None:
            nets[d.name] = {k: eq[1][k] for k in NETWORK_GROUPS}
        else:
            nets[d.name] = ps[0].network
    if not pulls:
        raise ConfigError(f"{str(root)!r} holds no complete pull files (rNNN/pull_<direction>.h5)")
    return Campaign(root=root, runs=runs, pulls=pulls, networks=nets, config=pulls[0].config)

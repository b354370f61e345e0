"""Parameter sweeps: the ``sweep:`` block of a campaign config, expanded into named points.

::

    sweep:
      grid:                       # cartesian product of the listed paths (last one fastest)
        linkers.count: [320, 640, 960, 1280]
        material.E: [5.0e8, 1.0e9]
      zip:                        # lists of equal length taken together: one more axis of the product
        filaments.length: [2.0, 3.0]
        filaments.elements: [2, 3]

A path is a dotted key of the config schema (``docs/config.md``; the config's own optional
sections such as ``central_filament`` included): e.g. ``linkers.count``, ``filaments.length``,
``material.E``, ``linkers.material.E``, ``pull.levels``, ``pull.directions``, ``pull.s``,
``equilibrate.refine``, ``box``, ``numerics.pull.max_cuts``.  Points are resolved in the stage form
(``pipelines.scene.merged``), where ``numerics.S.K`` is ``S.K``; the old path of a numerics key
(``pull.max_cuts``) is read with a warning naming the new one.  A point's value replaces the
resolved value at its path; the point's full config is that resolved config.  ``campaign`` and
``name`` cannot be swept (they do not change results).

A point's name lists its values in the order of the block, ``path=value`` joined by ``_``:
numbers in ``%g`` form, lists as their items joined by ``-`` (``linkers.count=640_pull.levels=1-10``);
characters other than letters, digits and ``._+-@=`` become ``~``.

Every error (an unknown path, a path naming a section, an empty list, unequal zip lengths, a value
that the scene validation refuses) is a ``ConfigError`` naming the path, raised before any work.
"""
import copy
import itertools
import re
from dataclasses import dataclass

from pipelines import checkpoint
from pipelines.config import ConfigError, no_unknown
from pipelines.scene import merged, parse_scene
from pipelines.schema import moved_to, stage_path, warn_moved

KINDS = ("grid", "zip")
MANIFEST = "sweep.json"  # a sweep folder's list of points (pipelines/campaign.py)
NOT_SWEPT = ("campaign", "name", "sweep")


@dataclass
class Point:
    """One sweep point: ``values`` {path: value} and the full resolved ``config``."""
    name: str
    values: dict
    config: dict


def base_config(cfg):
    """The scene config without its ``sweep`` block."""
    return {k: v for k, v in cfg.items() if k != "sweep"}


def is_sweep(cfg):
    return cfg.get("sweep") is not None


def _check_path(resolved, path, where):
    node, done = resolved, []
    for seg in path.split("."):
        if not isinstance(node, dict) or seg not in node:
            known = sorted(node) if isinstance(node, dict) else []
            inside = ".".join(done) or "the config"
            raise ConfigError(f"key {where!r}: unknown parameter path {path!r} (no {seg!r} in {inside}; "
                              f"known: {known})")
        node, done = node[seg], done + [seg]
    if done[0] in NOT_SWEPT:
        raise ConfigError(f"key {where!r}: {done[0]!r} settings cannot be swept")
    if isinstance(node, dict):
        raise ConfigError(f"key {where!r}: {path!r} is a section; sweep one of its values ({sorted(node)})")


def _axes(sweep, resolved):
    """[(paths, value tuples)] in the block's order: one axis per grid path, one for the zip."""
    if not isinstance(sweep, dict):
        raise ConfigError(f"key 'sweep': must be a mapping with 'grid' and/or 'zip', got {sweep!r}")
    no_unknown(sweep, KINDS, "sweep")
    axes, seen = [], set()
    for kind in KINDS:
        block = sweep.get(kind) or {}
        if not isinstance(block, dict):
            raise ConfigError(f"key 'sweep.{kind}': must be a mapping of parameter path -> list of values, "
                              f"got {block!r}")
        for path, values in block.items():
            where = f"sweep.{kind}.{path}"
            if path in seen:
                raise ConfigError(f"key {where!r}: {path!r} is swept twice")
            seen.add(path)
            _check_path(resolved, stage_path(path), where)
            if moved_to(path):
                warn_moved(str(path), moved_to(path))
            if not isinstance(values, list) or not values:
                raise ConfigError(f"key {where!r}: must be a non-empty list of values, got {values!r}")
        if kind == "grid":
            axes += [((p,), [(v,) for v in vs]) for p, vs in block.items()]
        elif block:
            lengths = {p: len(vs) for p, vs in block.items()}
            if len(set(lengths.values())) != 1:
                raise ConfigError(f"key 'sweep.zip': lists must have equal lengths, got {lengths}")
            axes.append((tuple(block), list(zip(*block.values()))))
    if not axes:
        raise ConfigError("key 'sweep': names no parameter (give sweep.grid and/or sweep.zip)")
    return axes


def _fmt(v):
    if isinstance(v, bool) or v is None:
        return str(v).lower()
    if isinstance(v, (int, float)):
        return f"{v:g}" if isinstance(v, float) else str(v)
    if isinstance(v, (list, tuple)):
        return "-".join(_fmt(x) for x in v)
    return str(v)


def point_name(values):
    """Folder name of a point: ``path=value`` joined by ``_`` (see the module docstring)."""
    return re.sub(r"[^A-Za-z0-9._+\-@=]", "~", "_".join(f"{p}={_fmt(v)}" for p, v in values.items()))


def _set(cfg, path, value):
    *head, last = path.split(".")
    node = cfg
    for seg in head:
        node = node[seg]
    node[last] = copy.deepcopy(value)


def expand(cfg):
    """[Point] of a config: its sweep's points, or one point named ``""`` without a sweep.

    Every point's config is validated (``parse_scene``); ConfigError names the path and the point.
    """
    base = base_config(cfg)
    resolved = checkpoint._plain(merged(base))
    if not is_sweep(cfg):
        parse_scene(resolved)
        return [Point("", {}, resolved)]
    axes = _axes(cfg["sweep"], resolved)
    points, names = [], {}
    for combo in itertools.product(*(vals for _, vals in axes)):
        values = {}
        for (paths, _), vals in zip(axes, combo):
            values.update(zip(paths, vals))
        pc = copy.deepcopy(resolved)
        for p, v in values.items():
            _set(pc, stage_path(p), v)
        name = point_name(values)
        try:
            parse_scene(pc)
        except ConfigError as err:
            raise ConfigError(f"sweep point {name}: {err}") from None
        if name in names:
            raise ConfigError(f"key 'sweep': points {names[name]} and {values} have the same folder name {name!r}")
        names[name] = values
        points.append(Point(name, values, pc))
    return points

"""Network scene configs (YAML) parsed into the ``Scene`` the stages consume.

The keys, their types, defaults, units and tiers are declared once, in ``pipelines/schema.py``
(documented in ``docs/config.md``: ``netforce config schema``).  ``merged`` validates a config in
the schema's layout (solver tuning under ``numerics:``) or the older one (numerics keys inside the
stage sections, read with a warning) and returns its *stage form*: the stage sections with their
numerics keys inside (``scene.pull["max_cuts"]``), every default filled in.  The stage form is what
checkpoints store (``Scene.raw``), sweeps address and campaign task keys hash (``pipelines/tasks.py``),
so a config and its rewrite in the other layout have the same tasks.  ``parse_scene`` adds the
checks between keys (element lengths against the box, increasing levels, the pull experiments).

Stage sections (``equilibrate``, ``pull``, ``campaign``) are documented in ``pipelines/equilibrate.py``,
``pipelines/pull.py`` and ``pipelines/campaign.py``.
"""
from dataclasses import dataclass, field

import numpy as np

from pipelines import schema
from pipelines.beam_problem import parse_stiffness
from pipelines.config import ConfigError, choice, items, nonnegative, number, positive, vector3

KB = 1.380649e-5  # Boltzmann constant, pN um / K

DEFAULTS = schema.resolve({})  # the stage form of the empty config: every default
DIRECTIONS = ("+t", "-t", "+n1", "-n1", "+n2", "-n2")
DEFAULT_LEVELS = (0.5, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 15, 20, 30, 40, 50, 60, 70, 80, 90, 100)  # pN


def ramp_levels(ramp_time, dt, f_max=DEFAULT_LEVELS[-1]):
    """The dynamic ramp's levels when none are given: the force at every time step, as the paper
    records it, ``F_k = f_max k / n`` for k = 1..n, n = round(ramp_time / dt) (pN)."""
    n = max(1, int(round(ramp_time / dt)))
    return [f_max * k / n for k in range(1, n + 1)]


def protocol_levels(p):
    """The levels of a ``pull`` section (resolved ``mode``) whose ``levels`` is null: every ramp
    step in mode dynamic, ``DEFAULT_LEVELS`` in mode static (pN)."""
    return ramp_levels(p["ramp_time"], p["dt"]) if p["mode"] == "dynamic" else list(DEFAULT_LEVELS)


def merged(cfg):
    """The stage form of ``cfg`` (either layout), defaults filled in; ConfigError naming the key."""
    return schema.resolve(cfg)


def stage_overrides(cfg):
    """A stage override config (``netforce pull --config``) with its ``numerics`` subsections moved
    into their stage sections (the form ``pipelines.equilibrate.scene_of`` lays over a stored config)."""
    cfg = cfg or {}
    for stage in schema.STAGES:  # a partial stage section is the user's, not a resolved one
        sec = cfg.get(stage)
        if isinstance(sec, dict) and not set(schema.LEGACY[stage]) <= set(sec):
            for k in [k for k in sec if k in schema.numerics_keys(stage)]:
                schema.warn_moved(f"{stage}.{k}", f"numerics.{stage}.{k}")
    out = {k: v for k, v in cfg.items() if k != "numerics"}
    num = cfg.get("numerics") or {}
    if not isinstance(num, dict):
        raise ConfigError(f"key 'numerics': must be a mapping, got {num!r}")
    for stage, sec in num.items():
        if stage not in schema.STAGES:
            raise ConfigError(f"key 'numerics.{stage}' is not recognised (allowed: {list(schema.STAGES)})")
        if not isinstance(sec, dict):
            raise ConfigError(f"key 'numerics.{stage}': must be a mapping, got {sec!r}")
        for k in sec:
            if k not in schema.numerics_keys(stage):
                raise ConfigError(f"key 'numerics.{stage}.{k}' is not recognised "
                                  f"(allowed: {sorted(schema.numerics_keys(stage))})")
            if k in (out.get(stage) or {}):
                raise ConfigError(f"key '{stage}.{k}': moved to 'numerics.{stage}.{k}', which is also given; "
                                  "keep one")
        out[stage] = {**(out.get(stage) or {}), **sec}
    return out


@dataclass
class Scene:
    """A validated scene (units um, pN, s, K)."""
    raw: dict
    seed: int
    box: np.ndarray
    n_filaments: int
    filament_length: float
    filament_elements: int
    central: dict = None
    explicit: list = field(default_factory=list)
    stiffness: object = None
    linker_stiffness: object = None
    viscosity: float = 1e-3
    temperature: float = 293.0
    drag_radius: float = None
    spin_drag_factor: float = 1e4
    linkers: dict = field(default_factory=dict)
    assemble: dict = field(default_factory=dict)
    equilibrate: dict = field(default_factory=dict)
    pull: dict = field(default_factory=dict)
    campaign: dict = field(default_factory=dict)

    @property
    def kT(self):
        return KB * self.temperature


def parse_scene(cfg):
    """Validate a scene config dict (ConfigError naming the bad key and value)."""
    c = merged(cfg)
    box = np.array(c["box"])
    f = c["filaments"]
    L, ne = f["length"], f["elements"]
    if L / ne >= 0.5 * box.min():
        raise ConfigError(f"key 'filaments.elements': element length filaments.length / filaments.elements = "
                          f"{L!r} um / {ne!r} = {L / ne:g} um must be below half the smallest box edge {box.min():g} um")
    stiffness = parse_stiffness(c["material"], c["section"])
    fl, lk = c["fluid"], c["linkers"]
    radius = fl["drag_radius"]
    radius = (4.0 * c["section"]["I"] / np.pi) ** 0.25 if radius is None else radius
    linkers = {k: v for k, v in lk.items() if k not in ("material", "section")}
    linkers["angle_window"] = _angle_window(lk["angle_window"])
    return Scene(raw=c, seed=c["seed"], box=box, n_filaments=f["count"], filament_length=L, filament_elements=ne,
                 central=_central(c.get("central_filament")), explicit=_explicit(f["explicit"], ne, box),
                 stiffness=stiffness,
                 linker_stiffness=parse_stiffness(lk["material"], lk["section"], "linkers.material", "linkers.section"),
                 viscosity=fl["viscosity"], temperature=fl["temperature"],
                 drag_radius=radius, spin_drag_factor=fl["spin_drag_factor"],
                 linkers=linkers, assemble=dict(c["assemble"]), equilibrate=dict(c["equilibrate"]),
                 pull=parse_pull(c["pull"]), campaign=dict(c["campaign"]))


def _explicit(segments, ne, box):
    """The ``filaments.explicit`` [start, end] pairs as (2, 3) arrays."""
    out = []
    for i, seg in enumerate(items(segments, "filaments.explicit") if segments is not None else []):
        if not isinstance(seg, list) or len(seg) != 2:
            raise ConfigError(f"key 'filaments.explicit[{i}]': must be [start, end] points, got {seg!r}")
        p = np.array([vector3(seg[0], f"filaments.explicit[{i}][0]"), vector3(seg[1], f"filaments.explicit[{i}][1]")])
        if np.linalg.norm(p[1] - p[0]) / ne >= 0.5 * box.min():
            raise ConfigError(f"key 'filaments.explicit[{i}]': elements longer than half the box")
        out.append(p)
    return out


def _central(cf):
    if cf is None:
        return None
    axis = np.array(cf["axis"])
    if np.linalg.norm(axis) == 0:
        raise ConfigError("key 'central_filament.axis': must not be zero")
    return {"length": cf["length"], "elements": cf["elements"], "axis": axis / np.linalg.norm(axis)}


def _angle_window(w):
    if w is None:
        return None
    if not isinstance(w, (list, tuple)) or len(w) != 2:
        raise ConfigError(f"key 'linkers.angle_window': must be [phi0, dphi] in rad or null, got {w!r}")
    return (number(w[0], "linkers.angle_window[0]"), number(w[1], "linkers.angle_window[1]"))


LOAD_POINTS = ("start", "mid", "end")
# Newton variants of every stage: the mixed-integration-point Newton (beamfem/mixed.py) or ordinary
NEWTON = ("mixed", "ordinary")


def experiment(token, where="direction"):
    """(direction, at) of a pull experiment ``DIR`` or ``DIR@AT``: DIR one of ``DIRECTIONS``; AT
    (optional) the load point's arc length on the loaded filament for this experiment, overriding
    ``pull.s``: ``start``, ``mid``, ``end`` or a number (um).  ``-t@start`` with ``pull.s: end``
    and ``+t`` gives the elongated scene's two tensile pulls, one at each end."""
    if not isinstance(token, str):
        raise ConfigError(f"key {where!r}: must be a direction string such as '+t' or '-t@start', got {token!r}")
    d, sep, at = token.partition("@")
    if d not in DIRECTIONS:
        raise ConfigError(f"key {where!r}: direction {d!r} unknown (in {token!r}): choose from {list(DIRECTIONS)}, "
                          "optionally with @start, @mid, @end or @<arc length in um>")
    if not sep:
        return d, None
    if at in LOAD_POINTS:
        return d, at
    try:
        v = float(at)
    except ValueError:
        v = -1.0
    if not (v >= 0.0 and np.isfinite(v)):
        raise ConfigError(f"key {where!r}: load point {at!r} (in {token!r}) must be start, mid, end or an arc "
                          "length >= 0 in um")
    return d, v


def parse_pull(p):
    """The ``pull`` section (see ``pipelines/pull.py``)."""
    dirs = p["directions"]
    dirs = [dirs] if isinstance(dirs, str) else items(dirs, "pull.directions")
    if not dirs:
        raise ConfigError("key 'pull.directions': must name at least one direction")
    for i, d in enumerate(dirs):
        experiment(d, f"pull.directions[{i}]")
    if len(set(dirs)) != len(dirs):
        raise ConfigError(f"key 'pull.directions': an experiment is listed twice in {dirs!r}")
    levels = items(p["levels"], "pull.levels") if p["levels"] is not None else protocol_levels(p)
    levels = [positive(v, f"pull.levels[{i}]") for i, v in enumerate(levels)]
    if not levels or any(b <= a for a, b in zip(levels, levels[1:])):
        raise ConfigError(f"key 'pull.levels': must be a non-empty increasing list of forces in pN, got {levels!r}")
    s = p["s"]
    if isinstance(s, str):
        s = choice(s, "pull.s", LOAD_POINTS)
    elif s is not None:
        s = nonnegative(s, "pull.s")
    return {**p, "directions": dirs, "levels": levels, "s": s}

"""Network scene configs (YAML): box, filaments, linkers, fluid and the stages' numerics.

Every key is optional except where noted; defaults are the paper's (docs/model.md section 1)::

    seed: 1
    box: [10, 10, 10]                        # um, periodic (cubic or rectangular)
    filaments: {count: 834, length: 4.0, elements: 4, explicit: null}
        # explicit: [[[x0, y0, z0], [x1, y1, z1]], ...] straight filaments placed as given (added
        # before the `count` random ones; their length is |end - start|, `elements` each)
    central_filament: {length: 20.0, elements: 100, axis: [1, 0, 0]}   # optional (elongated scene)
    material: {E: 1.0e9, nu: 0.3}            # pN/um^2
    section: {A: 1.9e-7, I: 2.85e-11, Ip: 5.7e-11}
    fluid: {viscosity: 1.0e-3, temperature: 293, drag_radius: null, spin_drag_factor: 1.0e4}
    linkers: {count: 10000, length: 0.1, tolerance: 0.002, k_on: 1.0e5, k_off: 0.0,
              spot_spacing: 0.1, max_per_spot: 1, angle_window: null,
              material: {E: 1.3e9, nu: 0.3}, section: {A: 4.75e-6, I: 4.49e-11, Ip: 8.98e-11}}
    assemble: {time: 1.5, dt: 0.01, checkpoint_every: 10, max_halvings: 10, restore_after: 4,
               tol_res: 1.0e-5, tol_inc: 1.0e-4, max_iter: 25, newton: mixed, reuse_factors: true,
               factor_precision: single}
    equilibrate: {method: static, time: 1.0, dt: 0.01, tol: 1.0e-8, growth: 4.0, max_steps: 400,
                  max_halvings: 12, max_iter: 25, regularization_time: 1.0e4, newton: mixed}
    pull: {directions: [+t, -t, +n1, -n1, +n2, -n2], levels: [0.5, 1, 2, ..., 10, 15, 20, 30, ..., 100],
           filament: null, s: null, shell: 0.5, shell_frame: wrapped, pin: positions, mode: static,
           ramp_time: 1.0, dt: 0.01, tol_res: 1.0e-10, max_iter: 25, max_cuts: 12,
           relax_steps: 2000, regularization_time: 1.0e4, newton: mixed, reuse_factors: true,
           redo_ordinary: first, relax_step_max_iter: 8}
    (newton: mixed = the mixed-integration-point Newton of beamfem/mixed.py, or ordinary;
     reuse_factors: a converging Newton iterate's tangent is solved with the last factors refined
     against it, factored only if that stalls: NewtonSettings.reuse_factorization;
     pull.redo_ordinary: a load-continuation attempt whose mixed solve fails is redone with
     ordinary Newton before the load step is cut: always, first (only a level's first attempt,
     not those after a cut) or never; pull.relax_step_max_iter: Newton iterations
     of one pseudo-time step of a hard level's relaxation (null: max_iter), as equilibrate.step_max_iter;
     factor_precision: single = a float32 Cholesky of the tangent's symmetric part first, refined
     against the tangent in double, the double chain after it: beamfem.linsolve.make_solver;
     assemble.tol_res / tol_inc: a Brownian step is accepted when ||R|| <= tol_res ||F_noise|| and
     one solve with the last factors estimates the state's remaining error below tol_inc, um / rad)
    campaign: {realizations: 2, jobs: null}

Stage sections (``equilibrate``, ``pull``, ``campaign``) are documented in ``pipelines/equilibrate.py``,
``pipelines/pull.py`` and ``pipelines/campaign.py``.

``drag_radius`` null means the circular section of the same I: r = (4 I / pi)^(1/4) (4C default).
"""
from dataclasses import dataclass, field

import numpy as np

from pipelines.beam_problem import parse_stiffness
from pipelines.config import (ConfigError, boolean, choice, get, integer, items, no_unknown, nonnegative, number,
                              positive, vector3)

KB = 1.380649e-5  # Boltzmann constant, pN um / K

DEFAULTS = {
    "seed": 1,
    "box": [10.0, 10.0, 10.0],
    "filaments": {"count": 834, "length": 4.0, "elements": 4, "explicit": None},
    "material": {"E": 1.0e9, "nu": 0.3},
    "section": {"A": 1.9e-7, "I": 2.85e-11, "Ip": 5.7e-11},
    "fluid": {"viscosity": 1.0e-3, "temperature": 293.0, "drag_radius": None, "spin_drag_factor": 1.0e4},
    "linkers": {"count": 10000, "length": 0.1, "tolerance": 0.002, "k_on": 1.0e5, "k_off": 0.0,
                "spot_spacing": 0.1, "max_per_spot": 1, "angle_window": None, "free_binding": "shell",
                "material": {"E": 1.3e9, "nu": 0.3}, "section": {"A": 4.75e-6, "I": 4.49e-11, "Ip": 8.98e-11}},
    "assemble": {"time": 1.5, "dt": 0.01, "checkpoint_every": 10, "max_halvings": 10, "restore_after": 4,
                 "tol_res": 1.0e-5, "tol_inc": 1.0e-4, "max_iter": 25, "newton": "mixed", "reuse_factors": True,
                 "factor_precision": "single"},
    "equilibrate": {"method": "static", "time": 1.0, "dt": 0.01, "tol": 1.0e-8, "growth": 4.0, "max_steps": 400,
                    "max_halvings": 12, "max_iter": 25, "regularization_time": 1.0e4, "refine": 0,
                    "refine_at": "start", "step_max_iter": 8, "newton": "mixed"},
    "pull": {"directions": ["+t", "-t", "+n1", "-n1", "+n2", "-n2"], "levels": None, "filament": None, "s": None,
             "shell": 0.5, "shell_frame": "wrapped", "pin": "positions", "mode": "static", "ramp_time": 1.0,
             "dt": 0.01, "tol_res": 1.0e-10, "max_iter": 25, "max_cuts": 12, "relax_steps": 2000,
             "regularization_time": 1.0e4, "prune": True,
             "refine_rounds": 3, "refine_psi": 1.0, "relax_after_cuts": 4, "prerefine": 0, "refine_near": [], "newton": "mixed",
             "reuse_factors": True, "redo_ordinary": "first", "relax_step_max_iter": 8},
    "campaign": {"realizations": 2, "jobs": None},
}
SECTIONS = set(DEFAULTS) | {"central_filament", "name"}

DIRECTIONS = ("+t", "-t", "+n1", "-n1", "+n2", "-n2")
DEFAULT_LEVELS = (0.5, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 15, 20, 30, 40, 50, 60, 70, 80, 90, 100)  # pN


def merged(cfg):
    """Config with defaults filled in (one level deep for mappings)."""
    no_unknown(cfg, SECTIONS, "")
    out = {}
    for k, v in DEFAULTS.items():
        u = cfg.get(k, None)
        if isinstance(v, dict):
            if u is not None and not isinstance(u, dict):
                raise ConfigError(f"key {k!r}: must be a mapping, got {u!r}")
            no_unknown(u or {}, set(v), k)
            out[k] = {**v, **(u or {})}
        else:
            out[k] = v if u is None else u
    for k in SECTIONS - set(DEFAULTS):
        if k in cfg:
            out[k] = cfg[k]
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
    seed = integer(c["seed"], "seed", minimum=0)
    box = np.array(vector3(c["box"], "box"))
    if np.any(box <= 0):
        raise ConfigError(f"key 'box': edges must be > 0, got {c['box']!r}")
    f = c["filaments"]
    n_f = integer(f["count"], "filaments.count", minimum=0)
    L = get(f, "length", "filaments", kind=positive)
    ne = integer(f["elements"], "filaments.elements", minimum=1)
    if L / ne >= 0.5 * box.min():
        raise ConfigError(f"key 'filaments.elements': element length {L / ne:g} um must be below half "
                          f"the smallest box edge {box.min():g} um")
    explicit = []
    if f["explicit"] is not None:
        for i, seg in enumerate(items(f["explicit"], "filaments.explicit")):
            if not isinstance(seg, list) or len(seg) != 2:
                raise ConfigError(f"key 'filaments.explicit[{i}]': must be [start, end] points, got {seg!r}")
            p = np.array([vector3(seg[0], f"filaments.explicit[{i}][0]"), vector3(seg[1], f"filaments.explicit[{i}][1]")])
            if np.linalg.norm(p[1] - p[0]) / ne >= 0.5 * box.min():
                raise ConfigError(f"key 'filaments.explicit[{i}]': elements longer than half the box")
            explicit.append(p)
    central = None
    if "central_filament" in c:
        cf = c["central_filament"]
        no_unknown(cf, {"length", "elements", "axis"}, "central_filament")
        axis = np.array(vector3(get(cf, "axis", "central_filament", [1.0, 0.0, 0.0]), "central_filament.axis"))
        if np.linalg.norm(axis) == 0:
            raise ConfigError("key 'central_filament.axis': must not be zero")
        central = {"length": get(cf, "length", "central_filament", kind=positive),
                   "elements": integer(get(cf, "elements", "central_filament"), "central_filament.elements", 1),
                   "axis": axis / np.linalg.norm(axis)}
    fl = c["fluid"]
    lk = c["linkers"]
    linkers = {"count": integer(lk["count"], "linkers.count", minimum=0),
               "length": get(lk, "length", "linkers", kind=positive),
               "tolerance": get(lk, "tolerance", "linkers", kind=nonnegative),
               "k_on": get(lk, "k_on", "linkers", kind=nonnegative),
               "k_off": get(lk, "k_off", "linkers", kind=nonnegative),
               "spot_spacing": get(lk, "spot_spacing", "linkers", kind=positive),
               "max_per_spot": integer(lk["max_per_spot"], "linkers.max_per_spot", minimum=1),
               "angle_window": lk["angle_window"],
               "free_binding": choice(lk["free_binding"], "linkers.free_binding", ("shell", "sphere"))}
    if linkers["angle_window"] is not None:
        w = lk["angle_window"]
        if not isinstance(w, (list, tuple)) or len(w) != 2:
            raise ConfigError(f"key 'linkers.angle_window': must be [phi0, dphi] in rad or null, got {w!r}")
        linkers["angle_window"] = (number(w[0], "linkers.angle_window[0]"), number(w[1], "linkers.angle_window[1]"))
    a = c["assemble"]
    assemble = {"time": get(a, "time", "assemble", kind=nonnegative),
                "dt": get(a, "dt", "assemble", kind=positive),
                "checkpoint_every": integer(a["checkpoint_every"], "assemble.checkpoint_every", 1),
                "max_halvings": integer(a["max_halvings"], "assemble.max_halvings", 0),
                "restore_after": integer(a["restore_after"], "assemble.restore_after", 1),
                "tol_res": get(a, "tol_res", "assemble", kind=positive),
                "tol_inc": get(a, "tol_inc", "assemble", kind=positive),
                "max_iter": integer(a["max_iter"], "assemble.max_iter", 1),
                "newton": choice(a["newton"], "assemble.newton", NEWTON),
                "reuse_factors": boolean(a["reuse_factors"], "assemble.reuse_factors"),
                "factor_precision": choice(a["factor_precision"], "assemble.factor_precision", ("single", "double"))}
    stiffness = parse_stiffness(c["material"], c["section"])  # validates the section before I is used
    I = c["section"].get("I", c["section"].get("Iy"))
    radius = fl["drag_radius"]
    radius = (4.0 * I / np.pi) ** 0.25 if radius is None else positive(radius, "fluid.drag_radius")
    return Scene(raw=c, seed=seed, box=box, n_filaments=n_f, filament_length=L, filament_elements=ne,
                 central=central, explicit=explicit,
                 stiffness=stiffness,
                 linker_stiffness=parse_stiffness(lk["material"], lk["section"], "linkers.material", "linkers.section"),
                 viscosity=get(fl, "viscosity", "fluid", kind=positive),
                 temperature=get(fl, "temperature", "fluid", kind=nonnegative),
                 drag_radius=radius, spin_drag_factor=get(fl, "spin_drag_factor", "fluid", kind=positive),
                 linkers=linkers, assemble=assemble, equilibrate=parse_equilibrate(c["equilibrate"]),
                 pull=parse_pull(c["pull"]), campaign=parse_campaign(c["campaign"]))


def parse_equilibrate(e):
    """The ``equilibrate`` section (see ``pipelines/equilibrate.py``)."""
    return {"method": choice(e["method"], "equilibrate.method", ("static", "damped")),
            "time": get(e, "time", "equilibrate", kind=nonnegative),
            "dt": get(e, "dt", "equilibrate", kind=positive),
            "tol": get(e, "tol", "equilibrate", kind=positive),
            "growth": _at_least(get(e, "growth", "equilibrate", kind=positive), 1.0, "equilibrate.growth"),
            "max_steps": integer(e["max_steps"], "equilibrate.max_steps", 1),
            "max_halvings": integer(e["max_halvings"], "equilibrate.max_halvings", 0),
            "max_iter": integer(e["max_iter"], "equilibrate.max_iter", 1),
            "regularization_time": get(e, "regularization_time", "equilibrate", kind=positive),
            "refine": integer(e["refine"], "equilibrate.refine", 0),
            "refine_at": choice(e["refine_at"], "equilibrate.refine_at", ("start", "end")),
            "step_max_iter": None if e["step_max_iter"] is None else
            integer(e["step_max_iter"], "equilibrate.step_max_iter", 1),
            "newton": choice(e["newton"], "equilibrate.newton", NEWTON)}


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
    levels = list(DEFAULT_LEVELS) if p["levels"] is None else items(p["levels"], "pull.levels")
    levels = [positive(v, f"pull.levels[{i}]") for i, v in enumerate(levels)]
    if not levels or any(b <= a for a, b in zip(levels, levels[1:])):
        raise ConfigError(f"key 'pull.levels': must be a non-empty increasing list of forces in pN, got {levels!r}")
    fil = p["filament"]
    if fil is not None:
        fil = integer(fil, "pull.filament", 0)
    s = p["s"]
    if isinstance(s, str):
        s = choice(s, "pull.s", LOAD_POINTS)
    elif s is not None:
        s = nonnegative(s, "pull.s")
    return {"directions": dirs, "levels": levels, "filament": fil, "s": s,
            "shell": get(p, "shell", "pull", kind=nonnegative),
            "shell_frame": choice(p["shell_frame"], "pull.shell_frame", ("wrapped", "unwrapped")),
            "pin": choice(p["pin"], "pull.pin", ("positions", "all")),
            "mode": choice(p["mode"], "pull.mode", ("static", "dynamic")),
            "ramp_time": get(p, "ramp_time", "pull", kind=positive),
            "dt": get(p, "dt", "pull", kind=positive),
            "tol_res": get(p, "tol_res", "pull", kind=positive),
            "max_iter": integer(p["max_iter"], "pull.max_iter", 1),
            "max_cuts": integer(p["max_cuts"], "pull.max_cuts", 0),
            "relax_steps": integer(p["relax_steps"], "pull.relax_steps", 1),
            "regularization_time": get(p, "regularization_time", "pull", kind=positive),
            "prune": boolean(p["prune"], "pull.prune"),
            "refine_rounds": integer(p["refine_rounds"], "pull.refine_rounds", 0),
            "refine_psi": get(p, "refine_psi", "pull", kind=positive),
            "relax_after_cuts": integer(p["relax_after_cuts"], "pull.relax_after_cuts", 0),
            "prerefine": integer(p["prerefine"], "pull.prerefine", 0),
            "refine_near": [positive(r, f"pull.refine_near[{i}]")
                            for i, r in enumerate(items(p["refine_near"], "pull.refine_near"))],
            "newton": choice(p["newton"], "pull.newton", NEWTON),
            "reuse_factors": boolean(p["reuse_factors"], "pull.reuse_factors"),
            "redo_ordinary": choice(p["redo_ordinary"], "pull.redo_ordinary", ("always", "first", "never")),
            "relax_step_max_iter": None if p["relax_step_max_iter"] is None else
            integer(p["relax_step_max_iter"], "pull.relax_step_max_iter", 1)}


def parse_campaign(c):
    """The ``campaign`` section (see ``pipelines/campaign.py``)."""
    jobs = c["jobs"]
    return {"realizations": integer(c["realizations"], "campaign.realizations", 1),
            "jobs": None if jobs is None else integer(jobs, "campaign.jobs", 1)}


def _at_least(v, lo, path):
    if v < lo:
        raise ConfigError(f"key {path!r}: must be >= {lo:g}, got {v!r}")
    return v

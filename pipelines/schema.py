"""The scene config schema: every key's type, default, unit, description and tier, declared once.

Two tiers.  The *scene* tier is the physics and the protocol a user sets (box, filaments, linkers,
fluid, the stages' times, steps, discretization and pull experiments).  The *numerics* tier, the
``numerics:`` section with one subsection per stage (``numerics.assemble``,
``numerics.equilibrate``, ``numerics.pull``), is solver tuning whose defaults need no touching::

    linkers: {count: 640}
    pull: {levels: [1, 10, 100]}
    numerics:
      pull: {max_cuts: 8}

The schema is the YAML surface and its validator (pydantic models, ``extra="forbid"``).  The stages
consume the *stage form* (``stage_form``): today's per-stage sections with the numerics keys inside
them (``scene.pull["max_cuts"]``); it is what checkpoints store, sweeps address and task keys hash.

Old locations: a numerics key written in its stage section (``pull: {max_cuts: 8}``) is read from
there with one ``DeprecatedKey`` warning naming the new key (``numerics.pull.max_cuts``).  A
section that holds every key that moved out of it (``LEGACY``) is a resolved stage section (a
checkpoint's stored config, a campaign task's config) and is read without warnings.

``python -m pipelines.schema --markdown > docs/config.md`` writes the documented schema.
"""
import sys
import typing
import warnings
from typing import Annotated, Any, Literal, Optional

from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictInt, ValidationError

from pipelines.config import ConfigError

Num = Annotated[float, Field(strict=True, allow_inf_nan=False)]  # ints accepted, bools and text refused
Int = StrictInt
Bool = StrictBool
Vec3 = Annotated[list[Num], Field(min_length=3, max_length=3)]
NEWTON = Literal["mixed", "ordinary"]
NEWTON_DOC = ("Newton variant: mixed (the mixed-integration-point Newton of beamfem/mixed.py) or "
              "ordinary")
REUSE_DOC = ("a converging Newton iterate's tangent is solved with the last factors refined against "
             "it, factored only if that stalls (NewtonSettings.reuse_factorization)")


def key(default, doc, unit="", type=None, **bounds):
    """One key: default, description, unit (um, pN, s, K, rad, ...), documented type for loosely
    typed keys, bounds (``gt``, ``ge``, ``lt``)."""
    extra = {k: v for k, v in (("unit", unit), ("type", type)) if v}
    return Field(default, description=doc, json_schema_extra=extra or None, **bounds)


class Section(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Filaments(Section):
    count: Int = key(834, "random straight filaments in the box", ge=0)
    length: Num = key(4.0, "length of each random filament", "um", gt=0)
    elements: Int = key(4, "beam elements per filament (below half the smallest box edge each)", ge=1)
    explicit: Optional[list] = key(None, "straight filaments placed as given, added before the random ones; "
                                   "their length is |end - start|, `elements` each", "um",
                                   "list of [[x0, y0, z0], [x1, y1, z1]] or null")


class CentralFilament(Section):
    length: Num = key(..., "length (required)", "um", gt=0)
    elements: Int = key(..., "beam elements (required)", ge=1)
    axis: Vec3 = key([1.0, 0.0, 0.0], "direction through the box centre (normalized)", type="[x, y, z], not zero")


class Material(Section):
    E: Num = key(1.0e9, "Young's modulus", "pN/um^2", gt=0)
    nu: Num = key(0.3, "Poisson ratio", gt=-1, lt=0.5)


class SectionProps(Section):
    A: Num = key(1.9e-7, "cross-section area", "um^2", gt=0)
    I: Num = key(2.85e-11, "second moment of area (both bending axes)", "um^4", gt=0)
    Ip: Num = key(5.7e-11, "polar moment of area", "um^4", gt=0)


class LinkerMaterial(Material):
    E: Num = key(1.3e9, "Young's modulus", "pN/um^2", gt=0)


class LinkerSection(SectionProps):
    A: Num = key(4.75e-6, "cross-section area", "um^2", gt=0)
    I: Num = key(4.49e-11, "second moment of area (both bending axes)", "um^4", gt=0)
    Ip: Num = key(8.98e-11, "polar moment of area", "um^4", gt=0)


class Fluid(Section):
    viscosity: Num = key(1.0e-3, "solvent viscosity", "pN s/um^2", gt=0)
    temperature: Num = key(293.0, "temperature of the assembly", "K", ge=0)
    drag_radius: Optional[Num] = key(None, "filament drag radius; null: the circular section of the same I, "
                                     "(4 I / pi)^(1/4)", "um", gt=0)
    spin_drag_factor: Num = key(1.0e4, "factor on the rotational drag about the filament axis", gt=0)


class Linkers(Section):
    count: Int = key(10000, "free linkers in the box", ge=0)
    length: Num = key(0.1, "linker rest length", "um", gt=0)
    tolerance: Num = key(0.002, "binding distance tolerance dL", "um", ge=0)
    k_on: Num = key(1.0e5, "binding rate during assembly", "1/s", ge=0)
    k_off: Num = key(0.0, "unbinding rate during assembly", "1/s", ge=0)
    spot_spacing: Num = key(0.1, "spacing of binding spots along a filament", "um", gt=0)
    max_per_spot: Int = key(1, "linkers bound to one spot at most", ge=1)
    angle_window: Optional[list] = key(None, "binding angle window [phi0, dphi] or null (any angle)", "rad",
                                       "[number, number] or null")
    free_binding: Literal["shell", "sphere"] = key(
        "sphere", "where a free linker binds: sphere = any spot within (L + dL)/2 (every shipped scene: 4C's "
        "shell [(L - dL)/2, (L + dL)/2] gives 57 % fewer crosslinks than the paper, docs/model_choices.md); "
        "shell = 4C's rule")
    material: LinkerMaterial = key(LinkerMaterial(), "linker beam material")
    section: LinkerSection = key(LinkerSection(), "linker beam cross-section")


class Assemble(Section):
    time: Num = key(1.5, "Brownian dynamics time with linker kinetics", "s", ge=0)
    dt: Num = key(0.01, "time step", "s", gt=0)
    checkpoint_every: Int = key(10, "steps between resume checkpoints (assembling.h5)", ge=1)


class Equilibrate(Section):
    method: Optional[Literal["static", "damped"]] = key(
        None, "static: pseudo-time relaxation and regularized Newton to `numerics.equilibrate.tol`; damped: the "
        "paper's damped dynamics; null: the `protocol`'s (quasi-static: static, paper: damped)", type="static, damped or null")
    time: Num = key(1.0, "damped dynamics time (method damped)", "s", ge=0)
    dt: Num = key(0.01, "time step (damped) or first pseudo-time step (static)", "s", gt=0)
    refine: Int = key(0, "halvings of every element before the relaxation; 0 keeps the assembly's elements (the "
                      "quick and tiny scenes, fast); the paper scenes set 1 with crosslink_nodes and say why", ge=0)
    crosslink_nodes: Bool = key(False, "after the halvings, a node at every crosslink attachment point farther "
                                "than 0.02 um from a node (pipelines/network/refine.py: with_crosslink_nodes)")
    checkpoint_every: Int = key(10, "damped steps between the points a killed run resumes from (equilibrating.h5, "
                                "written at the first such point after the checkpoint interval); the step after "
                                "one factors its tangent afresh, the others start on the last step's factors "
                                "(method damped)", ge=1)


class Pull(Section):
    directions: Any = key(["+t", "-t", "+n1", "-n1", "+n2", "-n2"],
                          "experiments: DIR or DIR@AT (AT: start, mid, end or an arc length in um)",
                          type="direction or list of directions")
    levels: Optional[list] = key(None, "recorded force levels, increasing; null: 0.5, 1, 2, ..., 10, 15, 20, 30, "
                                 "..., 100 (mode static), every time step of the ramp to 100 pN (mode dynamic, "
                                 "as the paper records it)", "pN", "list of numbers > 0 or null")
    filament: Optional[Int] = key(None, "loaded filament; null: the one whose midpoint is nearest the box centre",
                                  ge=0)
    s: Any = key(None, "load point's arc length; null: the filament's midpoint", "um",
                 "start, mid, end, number >= 0 or null")
    shell: Num = key(0.5, "pinned shell thickness at the box faces", "um", ge=0)
    shell_frame: Literal["wrapped", "unwrapped"] = key("wrapped", "frame the shell is measured in")
    pin: Literal["positions", "all"] = key("positions", "DOFs of the shell nodes held")
    mode: Optional[Literal["static", "dynamic"]] = key(
        None, "static: load continuation through the levels; dynamic: the paper's viscous ramp; null: the "
        "`protocol`'s (quasi-static: static, paper: dynamic)", type="static, dynamic or null")
    ramp_time: Num = key(1.0, "ramp time to the last level (mode dynamic)", "s", gt=0)
    dt: Num = key(0.01, "time step of the ramp (mode dynamic)", "s", gt=0)
    prerefine: Int = key(0, "halvings of every element before the pulls", ge=0)
    checkpoint_every: Int = key(10, "ramp levels between the points a killed pull resumes from (pull_DIR.partial.h5, "
                                "written at the first such point after the checkpoint interval); the step after "
                                "one factors its tangent afresh, the others start on the last step's factors "
                                "(mode dynamic; a static pull may resume at every level)", ge=1)
    refine_near: list[Annotated[Num, Field(gt=0)]] = key(
        [], "radii around the load point: a filament within r_k of it is halved once per such radius "
        "before the pulls (the rest keeps the equilibrated discretization); []: none", "um")


class Campaign(Section):
    realizations: Int = key(2, "networks per sweep point", ge=1)
    jobs: Optional[Int] = key(None, "local worker processes; null: all cores", ge=1)


class NumericsAssemble(Section):
    max_halvings: Int = key(10, "halvings of a failed Brownian step", ge=0)
    restore_after: Int = key(4, "converged steps before a halved step is doubled again", ge=1)
    tol_res: Num = key(1.0e-5, "a step is accepted when ||R|| <= tol_res ||F_noise||", gt=0)
    tol_inc: Num = key(1.0e-4, "... and the estimated remaining state error is below tol_inc", "um, rad", gt=0)
    max_iter: Int = key(25, "Newton iterations per step", ge=1)
    newton: NEWTON = key("mixed", NEWTON_DOC)
    reuse_factors: Bool = key(True, REUSE_DOC)
    factor_precision: Literal["single", "double"] = key(
        "single", "single: a float32 Cholesky of the tangent's symmetric part, refined in double, first "
        "(beamfem.linsolve.make_solver)")


class NumericsEquilibrate(Section):
    tol: Num = key(1.0e-8, "static residual 2-norm at equilibrium", "pN", gt=0)
    damped_tol: Num = key(1.0e-6, "a damped time step is converged when the 2-norm of its implicit Euler residual "
                          "is below damped_tol (and its Newton increment below tol_inc)", "pN", gt=0)
    tol_inc: Num = key(1.0e-6, "the Newton increment, or the increment estimated with the last factors, below "
                       "which a solve whose residual passes is converged (the damped steps, the static method's "
                       "Newton finish; docs/benchmarks.md section 28)", "um, rad", gt=0)
    restore_after: Int = key(1, "converged damped sub-steps in a row (ending on the doubled sub-step's grid) before "
                             "a halved one is doubled (method damped; docs/benchmarks.md section 32)", ge=1)
    start_halvings: Int = key(9, "halvings of dt the relaxation's first step starts with (at most max_halvings; "
                              "the damped method's first sub-step, the static method's first pseudo-time step): "
                              "the assembled state's forces need 7-9 at paper scale, and a failed step costs ten "
                              "converged ones (docs/benchmarks.md section 33)", ge=0)
    growth: Num = key(4.0, "pseudo-time step growth after a converged step", ge=1)
    max_steps: Int = key(400, "pseudo-time steps at most", ge=1)
    max_halvings: Int = key(12, "halvings of a failed step", ge=0)
    max_iter: Int = key(25, "Newton iterations of the final regularized solve", ge=1)
    regularization_time: Num = key(1.0e4, "iteration matrix K + C / regularization_time", "s", gt=0)
    refine_at: Literal["start", "end"] = key("start", "refine the assembled state (start) or each equilibrium "
                                             "(end); both reach the same equilibrium")
    step_max_iter: Optional[Int] = key(8, "Newton iterations of one pseudo-time step; null: max_iter", ge=1)
    newton: NEWTON = key("mixed", NEWTON_DOC)


class NumericsPull(Section):
    tol_res: Num = key(1.0e-6, "a level of the static pull (mode static) is converged when ||R|| < "
                       "tol_res F (and its Newton increment is below tol_inc); above the residual's round-off floor "
                       "of a paper-scale network (~4e-9 pN) from 0.5 pN on", gt=0)
    tol_inc: Num = key(1.0e-6, "... and the last Newton increment, or the increment estimated with the last "
                       "factors, is below tol_inc: the state's remaining error, 4 orders below the discretization's "
                       "(docs/benchmarks.md section 28)", "um, rad", gt=0)
    ramp_tol_res: Num = key(1.0e-4, "a time step of the ramp (mode dynamic) is converged when the 2-norm of its "
                            "implicit Euler residual is below ramp_tol_res F(t) (F at least 0.5 pN; and its Newton "
                            "increment below ramp_tol_inc): u.f within ~1e-6 of a 1e-6 tolerance, below the ramp's "
                            "own time-step error at every level (docs/benchmarks.md section 30)", gt=0)
    ramp_tol_inc: Num = key(1.0e-4, "... and the last Newton increment, or the increment estimated with the last "
                            "factors, is below ramp_tol_inc", "um, rad", gt=0)
    max_iter: Int = key(25, "Newton iterations per load step", ge=1)
    stall_after: Optional[Int] = key(8, "a load step's Newton attempt whose residual has not once fallen below its "
                                     "start's after this many updates fails there instead of running to max_iter; "
                                     "null: never (docs/benchmarks.md section 33)", ge=1)
    max_cuts: Int = key(12, "halvings of a failed load increment", ge=0)
    relax_steps: Int = key(2000, "pseudo-time steps of a hard level's relaxation", ge=1)
    regularization_time: Num = key(1.0e4, "iteration matrix K + C / regularization_time", "s", gt=0)
    prune: Bool = key(True, "load-free parts left out of the static solve and carried rigidly (exact)")
    refine_rounds: Int = key(3, "adaptive refinement reruns of a level that folds an element", ge=0)
    refine_psi: Num = key(1.0, "filaments with |Psi| above this are refined", "rad", gt=0)
    relax_after_cuts: Int = key(0, "cuts of a load increment before the pseudo-time relaxation (0: a level whose "
                                "load step fails is relaxed at once; docs/benchmarks.md section 17)", ge=0)
    newton: NEWTON = key("mixed", NEWTON_DOC)
    reuse_factors: Bool = key(True, REUSE_DOC)
    redo_ordinary: Literal["always", "first", "never"] = key(
        "first", "a failed mixed solve is redone with ordinary Newton before the step is cut: always, first "
        "(a level's first attempt only) or never")
    relax_step_max_iter: Optional[Int] = key(8, "Newton iterations of one relaxation step; null: max_iter", ge=1)
    relax_step_rtol: Optional[Num] = key(
        0.1, "a hard level's relaxation step is converged at this fraction of the static residual at its "
        "start (folded iterates then end the relaxation: refinement); null: every step to tol_res", gt=0)


class Numerics(Section):
    assemble: NumericsAssemble = key(NumericsAssemble(), "solver tuning of the assembly")
    equilibrate: NumericsEquilibrate = key(NumericsEquilibrate(), "solver tuning of the equilibration")
    pull: NumericsPull = key(NumericsPull(), "solver tuning of the pulls")


# what each protocol sets where the scene does not: (equilibrate.method, pull.mode)
PROTOCOLS = {"quasi-static": ("static", "static"), "paper": ("damped", "dynamic")}


class Scene(Section):
    name: Any = key(None, "label of the scene", type="text or null")
    seed: Int = key(1, "random seed (with the realization index)", ge=0)
    protocol: Literal["quasi-static", "paper"] = key(
        "quasi-static", "quasi-static: static equilibrium, then load continuation through the levels (the limit "
        "of slow loading); paper: the paper's 1 s damped relaxation, then its viscous ramp to 100 pN in 1 s, every "
        "time step recorded. Sets `equilibrate.method` and `pull.mode` where they are null")
    box: Annotated[list[Annotated[Num, Field(gt=0)]], Field(min_length=3, max_length=3)] = key(
        [10.0, 10.0, 10.0], "periodic box edges", "um", "[x, y, z], each > 0")
    filaments: Filaments = key(Filaments(), "random filaments")
    central_filament: Optional[CentralFilament] = key(None, "one long filament through the box centre (elongated "
                                                      "scene) or null")
    material: Material = key(Material(), "filament material")
    section: SectionProps = key(SectionProps(), "filament cross-section")
    fluid: Fluid = key(Fluid(), "solvent and drag")
    linkers: Linkers = key(Linkers(), "linkers and their binding")
    assemble: Assemble = key(Assemble(), "stage 1: Brownian assembly")
    equilibrate: Equilibrate = key(Equilibrate(), "stage 2: relaxation to equilibrium")
    pull: Pull = key(Pull(), "stage 3: point-force experiments")
    campaign: Campaign = key(Campaign(), "realizations and workers")
    numerics: Numerics = key(Numerics(), "solver tuning (defaults need no touching)")


STAGES = tuple(Numerics.model_fields)
# the numerics keys that were read from their stage section before the numerics tier existed: a
# section holding all of them is a resolved stage section (stored in checkpoints, passed to tasks)
LEGACY = {
    "assemble": ("max_halvings", "restore_after", "tol_res", "tol_inc", "max_iter", "newton", "reuse_factors",
                 "factor_precision"),
    "equilibrate": ("tol", "growth", "max_steps", "max_halvings", "max_iter", "regularization_time", "refine_at",
                    "step_max_iter", "newton"),
    "pull": ("tol_res", "max_iter", "max_cuts", "relax_steps", "regularization_time", "prune", "refine_rounds",
             "refine_psi", "relax_after_cuts", "newton", "reuse_factors", "redo_ordinary", "relax_step_max_iter"),
}


class DeprecatedKey(FutureWarning):
    """A numerics key read from its old place in a stage section."""


def numerics_keys(stage):
    return tuple(Numerics.model_fields[stage].annotation.model_fields)


def stage_path(path):
    """The stage-form path of a dotted config path: ``numerics.pull.max_cuts`` -> ``pull.max_cuts``."""
    parts = str(path).split(".")
    if len(parts) == 3 and parts[0] == "numerics" and parts[1] in STAGES:
        return ".".join(parts[1:])
    return str(path)


def moved_to(path):
    """``numerics.S.K`` if ``path`` is ``S.K``, a numerics key at its old place; else None."""
    parts = str(path).split(".")
    if len(parts) == 2 and parts[0] in STAGES and parts[1] in numerics_keys(parts[0]):
        return f"numerics.{path}"
    return None


def warn_moved(old, new):
    warnings.warn(f"key {old!r} moved to {new!r} (read from the old place)", DeprecatedKey, stacklevel=3)


def surface(cfg):
    """(cfg in the schema's layout, {new path: old path} of the keys moved, [(old, new)] to warn about).

    Numerics keys in a stage section move under ``numerics``; top-level nulls mean the default."""
    if not isinstance(cfg, dict):
        raise ConfigError(f"the config must be a mapping, got {cfg!r}")
    out = {k: v for k, v in cfg.items() if v is not None}
    moved, warn = {}, []
    for stage in STAGES:
        sec = out.get(stage)
        if not isinstance(sec, dict) or not set(sec) & set(numerics_keys(stage)):
            continue
        num = out.get("numerics") or {}
        if not isinstance(num, dict):
            raise ConfigError(f"key 'numerics': must be a mapping, got {num!r}")
        if not isinstance(num.get(stage) or {}, dict):
            raise ConfigError(f"key 'numerics.{stage}': must be a mapping, got {num[stage]!r}")
        target = dict(num.get(stage) or {})
        resolved = set(LEGACY[stage]) <= set(sec)
        for k in [k for k in sec if k in numerics_keys(stage)]:
            old, new = f"{stage}.{k}", f"numerics.{stage}.{k}"
            if k in target:
                raise ConfigError(f"key {old!r}: moved to {new!r}, which is also given; keep one")
            target[k] = sec[k]
            if not resolved:
                moved[new] = old
                warn.append((old, new))
        out[stage] = {k: v for k, v in sec.items() if k not in target}
        out["numerics"] = {**num, stage: target}
    return out, moved, warn


def validate(cfg):
    """The validated ``Scene`` model of a config in either layout, and the warnings it earns."""
    s, moved, warn = surface(cfg)
    try:
        model = Scene.model_validate(s)
    except ValidationError as err:
        raise _config_error(err, moved) from None
    return model, warn


def stage_form(model):
    """The stage form of a validated model: numerics keys inside their stage sections; ``name`` and
    ``central_filament`` only when given."""
    d = model.model_dump(exclude={"numerics"})
    for k in ("name", "central_filament"):
        if d[k] is None:
            del d[k]
    for stage in STAGES:
        d[stage].update(getattr(model.numerics, stage).model_dump())
    return _protocol_filled(d)


def _protocol_filled(d):
    """``d`` with a null ``equilibrate.method`` / ``pull.mode`` set from ``d["protocol"]``."""
    method, mode = PROTOCOLS[d["protocol"]]
    if d["equilibrate"]["method"] is None:
        d["equilibrate"]["method"] = method
    if d["pull"]["mode"] is None:
        d["pull"]["mode"] = mode
    return d


def resolve(cfg, warn=True):
    """The stage form of a config in either layout, defaults filled in (ConfigError naming the key)."""
    model, moved = validate(cfg)
    if warn:
        for old, new in moved:
            warn_moved(old, new)
    return stage_form(model)


def shown(cfg):
    """A config resolved in the schema's layout (what ``netforce config show`` prints)."""
    model, moved = validate(cfg)
    for old, new in moved:
        warn_moved(old, new)
    d = model.model_dump()
    for k in ("name", "central_filament"):
        if d[k] is None:
            del d[k]
    return _protocol_filled(d)


# --- errors ----------------------------------------------------------------------------------

def _path(loc):
    out = ""
    for seg in loc:
        out += f"[{seg}]" if isinstance(seg, int) else (f".{seg}" if out else str(seg))
    return out


def _model_at(loc):
    """The model class that holds the key at ``loc`` (for the allowed keys of a message)."""
    m = Scene
    for seg in loc[:-1]:
        f = m.model_fields.get(seg) if isinstance(seg, str) else None
        sub = _model_of(f.annotation) if f else None
        if sub is None:
            return m
        m = sub
    return m


def _model_of(ann):
    for a in (ann, *typing.get_args(ann)):
        if isinstance(a, type) and issubclass(a, BaseModel):
            return a
    return None


def _message(e, path, label):
    t, ctx = e["type"], e.get("ctx") or {}
    if t == "extra_forbidden":
        m = _model_at(e["loc"])
        hint = f"; solver settings go under 'numerics.{path.split('.')[0]}'" if path.split(".")[0] in STAGES \
            and len(e["loc"]) == 2 else ""
        return f"key {label} is not recognised (allowed: {sorted(m.model_fields)}{hint})"
    if t == "missing":
        return f"key {label} is missing"
    what = {"int_type": "must be an integer", "float_type": "must be a finite number",
            "finite_number": "must be a finite number", "bool_type": "must be true or false",
            "model_type": "must be a mapping", "dict_type": "must be a mapping", "list_type": "must be a list",
            "string_type": "must be text",
            "literal_error": f"must be one of [{ctx.get('expected', '').replace(' or ', ', ')}]",
            "greater_than": f"must be > {ctx.get('gt')}", "greater_than_equal": f"must be >= {ctx.get('ge')}",
            "less_than": f"must be < {ctx.get('lt')}",
            "too_short": f"must have {ctx.get('min_length')} items", "too_long":
            f"must have {ctx.get('max_length')} items"}.get(t, e["msg"])
    return f"key {label}: {what}, got {e['input']!r}"


def _config_error(err, moved):
    e = err.errors()[0]
    path = _path(e["loc"])
    label = repr(path)
    for new, old in moved.items():
        if path == new or path.startswith(new + "["):
            label = f"{old + path[len(new):]!r} (now {path!r})"
    return ConfigError(" ".join(_message(e, path, label).split()))


# --- documentation -------------------------------------------------------------------------

def _type_name(f):
    extra = f.json_schema_extra or {}
    if "type" in extra:
        return extra["type"]
    return _ann_name(f.annotation, f.metadata)


def _ann_name(ann, metadata=()):
    args = typing.get_args(ann)
    origin = typing.get_origin(ann)
    if origin is typing.Union and type(None) in args:
        inner = [a for a in args if a is not type(None)][0]
        return f"{_ann_name(inner, metadata)} or null"
    if origin is Literal:
        return "one of " + ", ".join(str(a) for a in args)
    if origin is Annotated:
        return _ann_name(args[0], (*metadata, *ann.__metadata__))
    if origin is list:
        return f"list of {_ann_name(args[0]).replace('number', 'numbers')}"
    base = {float: "number", int: "integer", bool: "boolean"}.get(ann, getattr(ann, "__name__", str(ann)))
    bounds = [f"{op} {getattr(m, attr):g}" for m in metadata
              for attr, op in (("gt", ">"), ("ge", ">="), ("lt", "<")) if getattr(m, attr, None) is not None]
    return " ".join([base, ", ".join(bounds)]) if bounds else base


def _default(f):
    if f.is_required():
        return "required"
    v = f.default
    if isinstance(v, BaseModel):
        return ""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, list):
        return "[" + ", ".join(_default_value(x) for x in v) + "]"
    return _default_value(v)


def _default_value(v):
    return f"{v:g}" if isinstance(v, float) else str(v)


def rows(model=Scene, prefix=""):
    """[(dotted key, type, default, unit, tier, description)] of every leaf key, in declaration order."""
    out = []
    for name, f in model.model_fields.items():
        path = f"{prefix}{name}"
        sub = _model_of(f.annotation)
        if sub is not None:
            out += rows(sub, path + ".")
            continue
        tier = "numerics" if path.startswith("numerics.") else "scene"
        out.append((path, _type_name(f), _default(f), (f.json_schema_extra or {}).get("unit", ""), tier,
                    f.description or ""))
    return out


def markdown():
    """docs/config.md: the schema as tables, one per section."""
    lines = ["# Scene config keys", "",
             "Generated from `pipelines/schema.py` by `python -m pipelines.schema --markdown > docs/config.md`",
             "(`netforce config schema` prints the same; `netforce config show CONFIG` prints a config resolved).",
             "", *_doc_intro(), ""]
    section = None
    for path, typ, default, unit, tier, doc in rows():
        head = ".".join(path.split(".")[:2 if path.startswith("numerics.") else 1])
        if "." not in path:
            head = "top level"
        if head != section:
            section = head
            lines += ["", f"## {head}", "", "| key | type | default | unit | tier | description |",
                      "|---|---|---|---|---|---|"]
        lines.append(f"| `{path}` | {typ} | {default} | {unit} | {tier} | {doc.replace('|', chr(92) + '|')} |")
    return "\n".join(lines) + "\n"


def _doc_intro():
    return ["Units: um, pN, s, K.  Tier *scene*: the physics and protocol a scene sets.  Tier *numerics*:",
            "solver tuning under `numerics.<stage>`, whose defaults need no touching.  A numerics key written in",
            "its stage section (`pull: {max_cuts: 8}`, the layout before the `numerics` section) is read with a",
            "warning naming its new key.  Unknown keys are refused.  Sweeps address these dotted paths",
            "(`docs/sweeps.md`)."]


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if argv != ["--markdown"]:
        print("usage: python -m pipelines.schema --markdown", file=sys.stderr)
        return 2
    sys.stdout.write(markdown())
    return 0


if __name__ == "__main__":
    sys.exit(main())

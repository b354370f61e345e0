"""Static beam structures described in YAML (``netforce beam``): parse, solve, report.

Contract (optional keys in brackets)::

    material: {E: 1.0e9, nu: 0.3}        # or G instead of nu; [shear_correction: 1.0]  (pN/um^2)
    section: {A: 1.9e-7, I: 2.85e-11, Ip: 5.7e-11}   # [Iy, Iz] for the g2, g3 axes (um^2, um^4)
    filaments:
      - points: [[0, 0, 0], [4, 0, 0]]   # reference centreline polyline, um
        elements: 4                      # [material, section]: per-filament overrides
    supports: [{filament: 0, s: 0.0, fix: clamped}]         # clamped | pinned, at nodes
    loads: [{filament: 0, s: 4.0, force: [0, 1e-4, 0]}, {filament: 0, s: 4.0, moment: [0, 0, 0.01]}]
    steps: 10                            # equal load increments
    probes: [{filament: 0, s: 4.0}]
    [newton: {tol_res: 1e-8, tol_inc: 1e-10, max_iter: 25, rt_sweeps: 3, rt_fresh_first: true}]
    [solver: auto]                       # a kind of beamfem.linsolve.make_solver

``newton.rt_sweeps``, ``newton.rt_fresh_first``: position/tangent sweeps after each Newton update
(``beamfem.newton``); the defaults (3, true) cut the elastica's Newton iterations, for one more
tangent per step, with the same converged answer (docs/benchmarks.md, section 1: plain Newton's
in brackets); ``rt_sweeps: 0`` is plain Newton.
Problems below ``linsolve.SMALL_N`` DOFs with the dense-LU solver ("auto") are solved by the
compiled path ``beamfem._dense_newton`` (``static.solve_static``), larger ones in Python.

``Iy`` bends about the section's g2 axis, ``Iz`` about g3; the triad's g2 is built from the
global axis least parallel to the filament (``beamfem.model.triad_from_tangent``).
"""
import numpy as np

from beamfem import post
from beamfem.loads import PointLoad, support_mask
from beamfem.model import BeamModel, Stiffness
from beamfem.newton import NewtonSettings
from beamfem.static import StaticProblem, solve_static
from pipelines.config import (ConfigError, boolean, choice, get, integer, items, no_unknown, nonnegative,
                              number, positive, vector3)

RT_SWEEPS = 3  # default position/tangent sweeps per Newton update (docs/benchmarks.md, section 1)
RT_FRESH_FIRST = True  # ... the first with a re-evaluated tangent
TOP_KEYS = {"material", "section", "filaments", "supports", "loads", "steps", "probes", "newton", "solver"}


def parse_stiffness(material, section, where_m="material", where_s="section"):
    """Stiffness from material {E, nu | G, shear_correction} and section {A, I | Iy, Iz, Ip}."""
    no_unknown(material, {"E", "nu", "G", "shear_correction"}, where_m)
    no_unknown(section, {"A", "I", "Iy", "Iz", "Ip"}, where_s)
    E = get(material, "E", where_m, kind=positive)
    if "G" in material and "nu" in material:
        raise ConfigError(f"keys '{where_m}.G' and '{where_m}.nu': give one of them, not both")
    if "G" in material:
        G = get(material, "G", where_m, kind=positive)
    else:
        nu = get(material, "nu", where_m, kind=number)
        if not -1.0 < nu < 0.5:
            raise ConfigError(f"key '{where_m}.nu': must lie in (-1, 0.5), got {nu!r}")
        G = E / (2.0 * (1.0 + nu))
    kappa = get(material, "shear_correction", where_m, 1.0, kind=positive)
    A = get(section, "A", where_s, kind=positive)
    if "I" in section:
        I2 = I3 = get(section, "I", where_s, kind=positive)
    else:
        I2 = get(section, "Iy", where_s, kind=positive)
        I3 = get(section, "Iz", where_s, kind=positive)
    Ip = get(section, "Ip", where_s, kind=positive)
    return Stiffness.from_material(E, G, A, I2, I3, Ip, kappa)


def _parse_filaments(cfg, base_material, base_section):
    fils = items(get(cfg, "filaments", ""), "filaments")
    if not fils:
        raise ConfigError("key 'filaments': must list at least one filament")
    polylines, nel, stiff = [], [], []
    for i, f in enumerate(fils):
        w = f"filaments[{i}]"
        no_unknown(f, {"points", "elements", "material", "section"}, w)
        pts = items(get(f, "points", w), f"{w}.points")
        if len(pts) < 2:
            raise ConfigError(f"key '{w}.points': needs at least 2 points, got {pts!r}")
        pts = np.array([vector3(p, f"{w}.points[{j}]") for j, p in enumerate(pts)])
        if np.any(np.linalg.norm(np.diff(pts, axis=0), axis=1) == 0):
            raise ConfigError(f"key '{w}.points': consecutive points coincide")
        polylines.append(pts)
        nel.append(get(f, "elements", w, kind=lambda v, p: integer(v, p, minimum=1)))
        mat = {**base_material, **get(f, "material", w, {})}
        sec = {**base_section, **get(f, "section", w, {})}
        stiff.append(parse_stiffness(mat, sec, f"{w}.material", f"{w}.section"))
    return polylines, nel, stiff


def _where_on(model, entry, w):
    fil = get(entry, "filament", w, kind=lambda v, p: integer(v, p, minimum=0))
    if fil >= len(model.filaments):
        raise ConfigError(f"key '{w}.filament': filament {fil} does not exist (there are {len(model.filaments)})")
    s = get(entry, "s", w, kind=nonnegative)
    length = model.filaments[fil].length
    if s > length * (1 + 1e-12):
        raise ConfigError(f"key '{w}.s': {s!r} exceeds the length {length:g} um of filament {fil}")
    return fil, min(s, length)


def build_problem(cfg):
    """(model, loads, supports, steps, probes, newton settings, solver kind) from a config dict."""
    no_unknown(cfg, TOP_KEYS, "")
    material = get(cfg, "material", "")
    section = get(cfg, "section", "")
    polylines, nel, stiff = _parse_filaments(cfg, material, section)
    model = BeamModel.from_polylines(polylines, nel, stiff)
    supports = []
    for i, sp in enumerate(items(get(cfg, "supports", "", []), "supports")):
        w = f"supports[{i}]"
        no_unknown(sp, {"filament", "s", "fix"}, w)
        fil, s = _where_on(model, sp, w)
        kind = choice(get(sp, "fix", w), f"{w}.fix", ("clamped", "pinned"))
        try:
            support_mask(model, [(fil, s, kind)])
        except ValueError as err:
            raise ConfigError(f"key '{w}.s': {err}") from None
        supports.append((fil, s, kind))
    loads = []
    for i, ld in enumerate(items(get(cfg, "loads", "", []), "loads")):
        w = f"loads[{i}]"
        no_unknown(ld, {"filament", "s", "force", "moment"}, w)
        fil, s = _where_on(model, ld, w)
        if "force" not in ld and "moment" not in ld:
            raise ConfigError(f"key '{w}': needs 'force' or 'moment'")
        loads.append(PointLoad.at(model, fil, s, force=get(ld, "force", w, None, kind=vector3),
                                  moment=get(ld, "moment", w, None, kind=vector3)))
    steps = get(cfg, "steps", "", 10, kind=lambda v, p: integer(v, p, minimum=1))
    probes = []
    for i, pr in enumerate(items(get(cfg, "probes", "", []), "probes")):
        w = f"probes[{i}]"
        no_unknown(pr, {"filament", "s"}, w)
        probes.append(_where_on(model, pr, w))
    nw = get(cfg, "newton", "", {})
    no_unknown(nw, {"tol_res", "tol_inc", "max_iter", "rt_sweeps", "rt_fresh_first"}, "newton")
    settings = NewtonSettings(tol_res=get(nw, "tol_res", "newton", 1e-8, kind=positive),
                              tol_inc=get(nw, "tol_inc", "newton", 1e-10, kind=positive),
                              max_iter=get(nw, "max_iter", "newton", 25, kind=lambda v, p: integer(v, p, 1)),
                              rt_sweeps=get(nw, "rt_sweeps", "newton", RT_SWEEPS, kind=lambda v, p: integer(v, p, 0)),
                              rt_fresh_first=get(nw, "rt_fresh_first", "newton", RT_FRESH_FIRST, kind=boolean))
    solver = get(cfg, "solver", "", "auto")
    return model, loads, supports, steps, probes, settings, solver


def _probe_record(model, fil, s):
    e, xi = model.locate(fil, s)
    pv = post.point_values(model, e, xi)
    return {"filament": fil, "s": s, **{k: [float(v) for v in pv[k]]
                                        for k in ("position", "displacement", "rotation", "tangent")}}


def _support_records(model, problem, supports):
    reac = problem.reactions()
    out = []
    for fil, s, kind in supports:
        from beamfem.loads import node_at
        node = node_at(model, fil, s)
        rec = {"filament": fil, "s": s, "fix": kind,
               "force": [float(v) for v in reac[model.node_field_dofs(node, "r")]]}
        if kind == "clamped":
            rec["moment"] = [float(v) for v in reac[model.node_field_dofs(node, "theta")]]
        out.append(rec)
    return out


def solve_config(cfg, progress=None):
    """Solve a beam config dict; returns ``{"steps": [...]}`` as in the CLI's JSON contract."""
    from beamfem.linsolve import make_solver
    model, loads, supports, steps, probes, settings, solver_kind = build_problem(cfg)
    try:  # "auto" is StaticProblem's default, built only if the Python path needs it
        solver = None if solver_kind == "auto" else make_solver(solver_kind)
    except (ValueError, ImportError) as err:
        raise ConfigError(f"key 'solver': {err}") from None
    fixed = support_mask(model, supports)
    problem = StaticProblem(model, loads, fixed, solver=solver, settings=settings)
    records = []

    def on_step(k, lam, its):
        e = post.energy(model)
        records.append({"load_factor": lam, "iterations": its, "energy": e["total"],
                        "energy_parts": {k2: e[k2] for k2 in post.ENERGY_PARTS},
                        "probes": [_probe_record(model, f, s) for f, s in probes],
                        "supports": _support_records(model, problem, supports)})
        if progress:
            progress(k, steps, lam, its)

    solve_static(problem, steps, on_step=on_step)
    return {"steps": records}

"""``netforce inspect FILE``: a summary of any netforce checkpoint (assembled, equilibrated, pull).

JSON keys (the contract; more may be added):

* assembled / equilibrated (and partial assembly) files: ``stage``, ``n_filaments``, ``n_elements``,
  ``n_crosslinks``, ``linkers`` (``free``, ``single``, ``double``), ``time_s``, ``box_um``,
  ``mean_segment_length_um`` (mean arc length between consecutive crosslink attachment points along
  a filament, over all filaments with two or more), ``max_residual`` (largest static residual entry
  over all DOFs, pN or pN um: stored by equilibrate, computed from the state otherwise);
  equilibrated files also ``method``, ``residual_norm``, ``converged``, ``iterations``.
* pull files: ``stage`` ("pull"), ``direction``, ``forces_pN``, ``load_point_displacement_um``
  (3-vectors), ``reaction_sum_pN`` (3-vectors: the sum of all reaction forces on the pinned shell),
  ``elastic_energy_aJ`` (minus the equilibrated one), ``iterations``, and ``load_filament``,
  ``load_s_um``, ``force_direction``, ``mode``, ``residual_norm_pN``, ``force_balance`` (largest
  |reaction_sum + F| / F over the levels).
"""
import numpy as np

from pipelines import checkpoint
from pipelines.config import ConfigError


def _segments(fil, s, n_filaments):
    """Mean distance between consecutive attachment points along filaments (um), or None."""
    fil, s = np.asarray(fil).reshape(-1), np.asarray(s).reshape(-1)
    gaps = []
    for f in range(n_filaments):
        pts = np.sort(s[fil == f])
        if len(pts) >= 2:
            gaps.append(np.diff(pts))
    return float(np.concatenate(gaps).mean()) if gaps else None


def _computed_max_residual(path):
    from pipelines.equilibrate import load_network
    from pipelines.mechanics import Mechanics
    attrs, _ = checkpoint.read(path)
    net, _, _ = load_network(path, attrs["stage"])
    return Mechanics(net).residual_norms()[1]


def summarize(path, compute_residual=True):
    """A JSON-ready dict summarizing the checkpoint at ``path`` (ConfigError if unreadable)."""
    attrs, g = checkpoint.read(path)
    stage = str(attrs["stage"])
    if stage == "pull":
        L = g["levels"]
        F = L["force_pN"]
        v = np.asarray(attrs["force_direction"], float)
        bal = np.abs(L["reaction_sum"] + F[:, None] * v).max(axis=1) / F
        return {"stage": stage, "direction": str(attrs["direction"]),
                "experiment": str(attrs.get("experiment", attrs["direction"])), "forces_pN": F.tolist(),
                "load_point_displacement_um": L["load_point_displacement"].tolist(),
                "reaction_sum_pN": L["reaction_sum"].tolist(), "elastic_energy_aJ": L["elastic_energy"].tolist(),
                "iterations": L["iterations"].astype(int).tolist(), "load_filament": int(attrs["load_filament"]),
                "load_s_um": float(attrs["load_s"]), "force_direction": v.tolist(), "mode": str(attrs["mode"]),
                "residual_norm_pN": L["residual_norm"].tolist() if "residual_norm" in L else None,
                "force_balance": float(bal.max()), "realization": int(attrs.get("realization", 0))}
    if stage not in ("assemble", "assemble-partial", "equilibrate"):
        raise ConfigError(f"checkpoint {str(path)!r} holds stage {stage!r}, which inspect does not know")
    f, cl, lk = g["filaments"], g["crosslinks"], g["linkers"]
    nf = len(f["endpoints"])
    state = lk["state"]
    out = {"stage": stage, "n_filaments": int(nf), "n_elements": int(len(f["element_nodes"])),
           "n_crosslinks": int(len(cl["reference_length"])),
           "linkers": {"free": int((state == 0).sum()), "single": int((state == 1).sum()),
                       "double": int((state == 2).sum())},
           "time_s": float(attrs["time_s"]), "box_um": g["box"]["edges"].tolist(),
           "mean_segment_length_um": _segments(cl["filament"], cl["s"], nf),
           "realization": int(attrs.get("realization", 0))}
    if "max_residual" in attrs:
        out["max_residual"] = float(attrs["max_residual"])
    else:
        out["max_residual"] = _computed_max_residual(path) if compute_residual else None
    if stage == "equilibrate":
        for k in ("method", "residual_norm", "converged", "iterations"):
            v = attrs[k]
            out[k] = v.item() if hasattr(v, "item") else str(v)
    return out


def text(summary):
    """Human-readable lines."""
    s = summary
    if s["stage"] == "pull":
        lines = [f"pull {s['direction']} ({s['mode']}): filament {s['load_filament']} at s = {s['load_s_um']:g} um, "
                 f"force direction {np.round(s['force_direction'], 4).tolist()}",
                 f"{'F/pN':>8} {'u.f/um':>12} {'|u|/um':>12} {'dE/aJ':>12} {'iters':>6}"]
        v = np.array(s["force_direction"])
        for F, u, E, it in zip(s["forces_pN"], s["load_point_displacement_um"], s["elastic_energy_aJ"], s["iterations"]):
            u = np.array(u)
            lines.append(f"{F:8.3g} {u @ v:12.5g} {np.linalg.norm(u):12.5g} {E:12.5g} {it:6d}")
        lines.append(f"force balance max |sum R + F|/F = {s['force_balance']:.2e}")
        return "\n".join(lines)
    L = s["linkers"]
    lines = [f"stage {s['stage']}: {s['n_filaments']} filaments, {s['n_elements']} elements, "
             f"{s['n_crosslinks']} crosslinks, box {s['box_um']} um, t = {s['time_s']:g} s",
             f"linkers: {L['free']} free, {L['single']} singly, {L['double']} doubly bound",
             f"mean segment length {s['mean_segment_length_um']} um, max residual {s['max_residual']}"]
    if s["stage"] == "equilibrate":
        lines.append(f"equilibrated by {s['method']}: residual norm {s['residual_norm']:.3e}, "
                     f"converged {s['converged']}, {s['iterations']} Newton iterations")
    return "\n".join(lines)

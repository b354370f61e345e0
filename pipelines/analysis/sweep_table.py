"""``analyze(DIR)`` of a sweep: one table of every point's summary quantities, and their figures.

A sweep folder holds ``sweep.json`` (``pipelines/campaign.py``): the points, their parameter
values and run folders.  For every point and realization ``rNNN`` the quantities of
``QUANTITIES`` are computed from that realization's pulls and equilibrated network alone (the
functions of ``stiffness``, ``network_stats``, ``axial``: the same numbers as ``summary.json``
restricted to one realization); the table gives, per point, the parameter values,
``n_realizations`` and for each quantity ``<q>_mean`` and ``<q>_std`` over the realizations (sample
standard deviation, ddof 1; null with one realization).  A realization with no complete pull is
left out.

Outputs: ``sweep_table.csv`` and ``sweep_table.json`` (``{"parameters": [...], "quantities":
[...], "rows": [...]}``), and per quantity ``figures/sweep_<q>.png`` (and ``.pdf``): the mean
against the first swept parameter with the realization spread as error bars, one line per
combination of the other swept parameters (a parameter whose values are not all numbers is drawn
at equally spaced positions labelled with its values).
"""
import csv
import json
from pathlib import Path

import numpy as np

from pipelines.analysis import axial, network_stats, stiffness
from pipelines.analysis.loading import load_campaign
from pipelines.config import ConfigError
from pipelines.sweep import MANIFEST
# per realization: network numbers; spring constants (pN/um) averaged over the realization's pulls
# (all, axial, transverse: stiffness_summary); mean axial force at the largest force (pN)
QUANTITIES = ("n_crosslinks", "mean_segment_length_um", "largest_component_fraction",
              "k_low", "k_low_axial", "k_low_transverse", "k_high", "k_high_axial", "k_high_transverse",
              "axial_force_max")
UNITS = {"n_crosslinks": "", "mean_segment_length_um": "um", "largest_component_fraction": "",
         "axial_force_max": "pN"}


def is_sweep_dir(root):
    return (Path(root) / MANIFEST).is_file()


def realization_quantities(pulls, network):
    """QUANTITIES of one realization: its pulls and its equilibrated network groups."""
    net = network_stats.network_statistics({"r": network})["per_network"]["r"]
    out = {"n_crosslinks": net["n_crosslinks"], "mean_segment_length_um": net["mean_segment_length_um"],
           "largest_component_fraction": net["largest_component_fraction"]}
    k = stiffness.stiffness_summary(stiffness.stiffness_table(pulls))
    out.update({q: k[f"{q}_mean"] for q in QUANTITIES if q.startswith("k_")})
    out["axial_force_max"] = axial.axial_force_summary(pulls)["axial_force_max"]["mean"]
    return out


def _spread(values):
    x = np.array([np.nan if v is None else v for v in values], float)
    x = x[np.isfinite(x)]
    mean = float(x.mean()) if len(x) else None
    return mean, (float(x.std(ddof=1)) if len(x) > 1 else None)


def point_row(point, folder):
    """Table row of one point: name, parameter values, n_realizations, <q>_mean and <q>_std."""
    try:
        c = load_campaign(folder)
    except ConfigError:
        return None
    per = [realization_quantities(ps, c.networks[run]) for run, ps in c.by_run().items()]
    row = {"point": point["name"], **point["values"], "n_realizations": len(per)}
    for q in QUANTITIES:
        row[f"{q}_mean"], row[f"{q}_std"] = _spread([p[q] for p in per])
    return row


def sweep_table(root):
    """(parameter paths, rows) of the sweep in ``root`` (points without a complete pull left out)."""
    root = Path(root)
    manifest = json.loads((root / MANIFEST).read_text())
    params = list(dict.fromkeys(k for p in manifest["points"] for k in p["values"]))
    rows = [r for p in manifest["points"] if (r := point_row(p, root / p["folder"])) is not None]
    if not rows:
        raise ConfigError(f"sweep {str(root)!r} holds no point with a complete pull file")
    return params, rows


def _cell(v):
    if isinstance(v, (list, tuple)):
        return json.dumps(v)
    return "" if v is None else v


def write_table(params, rows, out_dir):
    """``sweep_table.csv`` and ``sweep_table.json`` in ``out_dir``; returns both paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cols = ["point", *params, "n_realizations", *(f"{q}_{s}" for q in QUANTITIES for s in ("mean", "std"))]
    csv_path, json_path = out_dir / "sweep_table.csv", out_dir / "sweep_table.json"
    with open(csv_path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: _cell(r.get(k)) for k in cols})
    json_path.write_text(json.dumps({"parameters": params, "quantities": list(QUANTITIES), "rows": rows}, indent=1))
    return [csv_path, json_path]


def _axis(values):
    """x positions and tick labels of a parameter's values (numbers as they are, others in order)."""
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return [float(v) for v in values], None
    labels = list(dict.fromkeys(json.dumps(v) for v in values))
    return [float(labels.index(json.dumps(v))) for v in values], labels


def draw(params, rows, fig_dir):
    """One figure per quantity against the first swept parameter; returns the files."""
    from pipelines.analysis.figures import plt, save
    x_param, others = params[0], params[1:]
    xs, labels = _axis([r[x_param] for r in rows])
    files = []
    for q in QUANTITIES:
        fig, ax = plt.subplots(figsize=(5, 3.6))
        series = {}
        for x, r in zip(xs, rows):
            series.setdefault(tuple(json.dumps(r[p]) for p in others), []).append((x, r[f"{q}_mean"], r[f"{q}_std"]))
        for key, pts in series.items():
            pts = sorted((x, m, s) for x, m, s in pts if m is not None)
            if not pts:
                continue
            x, m, s = (np.array([v if v is not None else np.nan for v in col], float) for col in zip(*pts))
            label = ", ".join(f"{p} = {v}" for p, v in zip(others, key)) or None
            ax.errorbar(x, m, yerr=np.nan_to_num(s), marker="o", capsize=3, label=label)
        if labels:
            ax.set_xticks(range(len(labels)), labels, rotation=30)
        ax.set_xlabel(x_param)
        ax.set_ylabel(f"{q} ({UNITS.get(q, 'pN/um')})" if UNITS.get(q, "pN/um") else q)
        if others and ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
        files += save(fig, fig_dir, f"sweep_{q}")
    return files


def analyze_sweep(root, out_dir=None, figures_dir=None):
    """Table and figures of the sweep in ``root``; returns {"table": paths, "figures": paths, "rows": n}."""
    out_dir = Path(out_dir) if out_dir else Path(root)
    params, rows = sweep_table(root)
    table = write_table(params, rows, out_dir)
    return {"table": table, "figures": draw(params, rows, Path(figures_dir) if figures_dir else out_dir / "figures"),
            "rows": len(rows)}

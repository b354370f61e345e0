"""Network statistics of the equilibrated networks (one per realization).

* crosslink count: doubly bound linkers (crosslink beams) per network;
* segment length: arc length between consecutive crosslink attachment points along a filament
  (all filaments with >= 2 attachments; pooled over networks), um;
* crosslinks per filament: attachment points per filament (a crosslink counts once on each of its
  two filaments);
* largest connected component: fraction of filaments in the largest cluster of the
  filament-crosslink graph.
"""
import numpy as np

from pipelines.network.components import filament_components


def segment_lengths(network):
    cl = network["crosslinks"]
    fil = np.asarray(cl["filament"]).reshape(-1)
    s = np.asarray(cl["s"], float).reshape(-1)
    nf = len(network["filaments"]["endpoints"])
    gaps = [np.diff(np.sort(s[fil == f])) for f in range(nf) if (fil == f).sum() >= 2]
    return np.concatenate(gaps) if gaps else np.zeros(0)


def crosslinks_per_filament(network):
    fil = np.asarray(network["crosslinks"]["filament"]).reshape(-1)
    nf = len(network["filaments"]["endpoints"])
    return np.bincount(fil, minlength=nf)


def components(network):
    """Component label of every filament (its component's smallest filament index)."""
    return filament_components(len(network["filaments"]["endpoints"]), network["crosslinks"]["filament"])


def largest_component_fraction(network):
    c = components(network)
    return float(np.bincount(c).max() / len(c)) if len(c) else 0.0


def network_statistics(networks):
    """Per-network numbers and pooled means; ``networks``: {run: network groups}."""
    per, gaps, cpf = {}, [], []
    for run, net in sorted(networks.items()):
        g = segment_lengths(net)
        c = crosslinks_per_filament(net)
        gaps.append(g)
        cpf.append(c)
        per[run] = {"n_filaments": int(len(c)), "n_crosslinks": int(len(net["crosslinks"]["reference_length"])),
                    "mean_segment_length_um": float(g.mean()) if len(g) else None,
                    "crosslinks_per_filament_mean": float(c.mean()) if len(c) else None,
                    "largest_component_fraction": largest_component_fraction(net)}
    gaps = np.concatenate(gaps) if gaps else np.zeros(0)
    cpf = np.concatenate(cpf) if cpf else np.zeros(0)
    n = [v["n_crosslinks"] for v in per.values()]
    return {"per_network": per, "n_crosslinks_mean": float(np.mean(n)) if n else None,
            "n_crosslinks_min": int(min(n)) if n else None, "n_crosslinks_max": int(max(n)) if n else None,
            "mean_segment_length_um": float(gaps.mean()) if len(gaps) else None,
            "crosslinks_per_filament_mean": float(cpf.mean()) if len(cpf) else None,
            "largest_component_fraction_mean": float(np.mean([v["largest_component_fraction"] for v in per.values()]))
            if per else None,
            "segment_lengths_um": gaps, "crosslinks_per_filament": cpf}

"""Element measures: on which elements the per-element quantities of a pull are read.

* ``assembly`` (default): the assembly's elements, the paper's (4 per 4 um filament, 1 um; the
  elongated scene's central filament 100 of 0.2 um), whatever discretization the pull solved.  An
  assembly element that the equilibration or the pull refined into 2^k sub-elements gets the sum of
  their energies, and the length-weighted mean of their centre axial forces (the midpoint rule for
  the mean axial force over the element; on an unrefined element, its centre value).  Energies and
  chain fractions are then comparable between discretizations: an element's energy grows with its
  length, so a threshold E_th selects other material on shorter elements.
* ``solved``: the elements the pull solved, as stored.

A solved element belongs to the assembly element of its filament that contains it, by arc length
(``summing_matrix``): halvings and nodes added at crosslinks keep the assembly's element boundaries.
"""
import numpy as np
import scipy.sparse as sp

from pipelines.config import ConfigError

MEASURES = ("assembly", "solved")


def assembly_counts(config, n_filaments):
    """Assembly elements per filament (nf,) of the scene ``config`` (the central filament first,
    then the explicit ones, then the random ones: ``random_filaments``)."""
    from pipelines.scene import parse_scene
    scene = parse_scene(config)
    n0 = ([scene.central["elements"]] if scene.central is not None else []) + \
        [scene.filament_elements] * (len(scene.explicit) + scene.n_filaments)
    if len(n0) != n_filaments:
        raise ConfigError(f"the pull's config describes {len(n0)} filaments, its network has {n_filaments}: "
                          f"cannot map its elements onto the assembly's")
    return np.asarray(n0, np.int64)


def summing_matrix(element_filament, element_length, n0):
    """Sparse (n_measure, ne) 0/1 matrix: row i sums the solved elements of assembly element i.

    The solved elements of filament f (numbered along it in index order; lengths in um) cover it
    from s = 0; assembly element k of its ``n0[f]`` equal ones spans [k, k + 1] L_f / n0[f].  Each
    solved element must lie inside one of them (a halving or a node added inside an element
    keeps the assembly's boundaries): ConfigError otherwise."""
    ef = np.asarray(element_filament, np.int64)
    l = np.asarray(element_length, float)
    n0 = np.asarray(n0, np.int64)
    order = np.argsort(ef, kind="stable")  # elements of each filament in their order along it
    fo, lo = ef[order], l[order]
    end = np.cumsum(lo)
    first_of = np.searchsorted(fo, fo, side="left")
    end -= np.concatenate([[0.0], end])[first_of]  # arc length at each element's end, per filament
    start = end - lo
    length = np.zeros(len(n0))
    np.maximum.at(length, fo, end)
    unit = length[fo] / n0[fo]
    k0 = np.floor(start / unit + 1e-9).astype(np.int64)
    k1 = np.ceil(end / unit - 1e-9).astype(np.int64) - 1
    if np.any(k0 != k1):
        raise ConfigError("a filament's solved elements are not a refinement of its assembly elements "
                          f"({np.bincount(ef, minlength=len(n0)).tolist()} elements against {n0.tolist()})")
    first = np.concatenate([[0], np.cumsum(n0)[:-1]])
    row = np.empty(len(ef), np.int64)
    row[order] = first[fo] + np.clip(k0, 0, n0[fo] - 1)
    return sp.csr_matrix((np.ones(len(ef)), (row, np.arange(len(ef)))), shape=(int(n0.sum()), len(ef)))

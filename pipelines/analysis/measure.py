"""Element measures: on which elements the per-element quantities of a pull are read.

* ``assembly`` (default): the assembly's elements, the paper's (4 per 4 um filament, 1 um; the
  elongated scene's central filament 100 of 0.2 um), whatever discretization the pull solved.  An
  assembly element that the equilibration or the pull refined into 2^k sub-elements gets the sum of
  their energies, and the length-weighted mean of their centre axial forces (the midpoint rule for
  the mean axial force over the element; on an unrefined element, its centre value).  Energies and
  chain fractions are then comparable between discretizations: an element's energy grows with its
  length, so a threshold E_th selects other material on shorter elements.
* ``solved``: the elements the pull solved, as stored.

Element ``j`` of filament ``f`` (elements numbered along the filament, the ``from_polylines``
layout) with ``n_f`` solved and ``n0_f`` assembly elements belongs to assembly element
``j * n0_f // n_f`` of that filament (refinement halves every element of a filament).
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


def summing_matrix(element_filament, n_solved, n0):
    """Sparse (n_measure, ne) 0/1 matrix: row i sums the solved elements of assembly element i."""
    ef = np.asarray(element_filament, np.int64)
    n_solved, n0 = np.asarray(n_solved, np.int64), np.asarray(n0, np.int64)
    if np.any(n_solved % n0):
        raise ConfigError("a filament's element count is not a refinement of its assembly count "
                          f"({n_solved.tolist()} against {n0.tolist()})")
    order = np.argsort(ef, kind="stable")  # elements of each filament in their order along it
    j = np.empty(len(ef), np.int64)
    start = np.concatenate([[0], np.cumsum(n_solved)[:-1]])
    j[order] = np.arange(len(ef)) - np.repeat(start, n_solved)
    first = np.concatenate([[0], np.cumsum(n0)[:-1]])
    row = first[ef] + j * n0[ef] // n_solved[ef]
    return sp.csr_matrix((np.ones(len(ef)), (row, np.arange(len(ef)))), shape=(int(n0.sum()), len(ef)))

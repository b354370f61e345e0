"""Binding spots on filaments (docs/model.md section 4 "Binding spots"; docs/linkers.md).

Spots sit at arc lengths s = 0, ds, 2 ds, ... <= L (+1e-7) of each filament's straight reference
configuration [P spacing 0.1 um; 4C placement]. A spot keeps its element and element parameter
xi in [-1, 1] for life; its current position and triad are interpolated by the mechanics.
A spot exactly on an interior node belongs to the element on its left [4C]; the spot at s = 0 belongs
to the filament's first element.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: tolerance (um) of the spot count formula and of "exactly on a node" [4C uses 1e-7 for the count]
NODE_TOL = 1e-7


@dataclass
class Spots:
    """All binding spots of a network; index = global spot id (filament-major, increasing s).

    filament (n,) int   owning filament
    element  (n,) int   global element id (fixed for life)
    xi       (n,) float element parameter in [-1, 1]: xi = 2 (s - s_start)/l - 1 (straight reference)
    s        (n,) float arc length along the filament's reference configuration
    first    (n_filaments + 1,) int  spots of filament f are first[f]:first[f+1]
    """

    filament: np.ndarray
    element: np.ndarray
    xi: np.ndarray
    s: np.ndarray
    first: np.ndarray

    @property
    def n(self) -> int:
        return int(self.filament.shape[0])

    def __len__(self) -> int:
        return self.n

    def as_arrays(self) -> dict:
        return {"filament": self.filament, "element": self.element, "xi": self.xi, "s": self.s,
                "first": self.first}

    @classmethod
    def from_arrays(cls, d) -> "Spots":
        return cls(*(np.asarray(d[k]) for k in ("filament", "element", "xi", "s", "first")))


def spots_per_filament(length, spacing=0.1) -> int:
    """floor((L + 1e-7)/spacing) + 1 (41 for 4 um at 0.1 um)."""
    return int(np.floor((float(length) + NODE_TOL) / spacing)) + 1


def make_spots(filament_lengths, element_starts, element_lengths, spacing=0.1) -> Spots:
    """Create the binding spots of all filaments.

    filament_lengths (n_f,)  reference length of each filament (um)
    element_starts   (n_f,)  global id of the first element of filament f; the elements of f are
                             element_starts[f] .. element_starts[f+1]-1 (the last filament runs to the
                             end of element_lengths), i.e. elements are numbered contiguously per filament
                             in order of increasing arc length
    element_lengths  (n_e,)  reference length of every element, indexed by global element id
    spacing                  spot spacing ds (um), default 0.1 [P]
    """
    Lf = np.atleast_1d(np.asarray(filament_lengths, dtype=float))
    starts = np.atleast_1d(np.asarray(element_starts, dtype=np.int64))
    le = np.atleast_1d(np.asarray(element_lengths, dtype=float))
    if spacing <= 0:
        raise ValueError(f"spacing must be > 0, got {spacing}")
    if starts.shape != Lf.shape:
        raise ValueError(f"element_starts has {starts.size} entries for {Lf.size} filaments")
    ends = np.append(starts[1:], le.size)
    fil, ele, xis, ss, first = [], [], [], [], [0]
    for f in range(Lf.size):
        e0, e1 = int(starts[f]), int(ends[f])
        if e1 <= e0:
            raise ValueError(f"filament {f} has no elements (element_starts {e0}, next {e1})")
        lf = le[e0:e1]
        if np.any(lf <= 0):
            raise ValueError(f"filament {f}: element lengths must be > 0")
        nodes = np.concatenate([[0.0], np.cumsum(lf)])
        if abs(nodes[-1] - Lf[f]) > 1e-6 * max(1.0, Lf[f]):
            raise ValueError(f"filament {f}: element lengths sum to {nodes[-1]}, filament length {Lf[f]}")
        n = spots_per_filament(Lf[f], spacing)
        s = np.minimum(np.arange(n) * spacing, Lf[f])
        # element j owns (node_j, node_{j+1}]; a spot within NODE_TOL of an interior node goes left
        j = np.searchsorted(nodes[1:-1], s - NODE_TOL, side="right")
        j = np.minimum(j, lf.size - 1)
        xi = np.clip(2.0 * (s - nodes[j]) / lf[j] - 1.0, -1.0, 1.0)
        fil.append(np.full(n, f, dtype=np.int64))
        ele.append(e0 + j)
        xis.append(xi)
        ss.append(s)
        first.append(first[-1] + n)
    return Spots(np.concatenate(fil), np.concatenate(ele).astype(np.int64), np.concatenate(xis),
                 np.concatenate(ss), np.asarray(first, dtype=np.int64))

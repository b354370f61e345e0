"""Linker kinetics: free diffusion, binding and unbinding of explicit linkers (docs/linkers.md).

Pure geometry/probability, no mechanics. The assembly loop calls, once per (sub-)step after the
mechanical solve has converged (docs/model.md section 4 "Per-step order"):

    diffuse_free(linkers, D, dt, box, rng)          # free linkers: Brownian points
    follow_spots(linkers, spot_pos, box)            # bound linkers: on their spot / midpoint
    ev_on = binding_pass(linkers, spots, spot_pos, spot_g1, box, params, dt, rng)
    ev_off = unbinding_pass(linkers, params, dt, rng)   # no-op (no RNG draws) when k_off <= 1e-8

and creates a linker beam element for every BindEvent with new_state == 2 (and deletes one for
every UnbindEvent with old_state == 2). Units um, pN, s. Randomness only from the ``rng``
(a ``numpy.random.Generator``) passed in.

Periodic box [0, box)^3 (rectangular, edge lengths ``box`` (3,)): all distances are minimum-image
(netforce deviation from 4C, which uses raw wrapped coordinates; docs/model.md section 5).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import _cells
from .spots import Spots, make_spots, spots_per_filament  # noqa: F401  (re-exported)

#: Boltzmann constant in pN um / K
KB = 1.380649e-5

FREE, SINGLE, DOUBLE = 0, 1, 2


# ----------------------------------------------------------------------------- periodic helpers

def as_box(box) -> np.ndarray:
    b = np.asarray(box, dtype=float)
    b = np.full(3, float(b)) if b.ndim == 0 else b.reshape(3)
    if np.any(b <= 0):
        raise ValueError(f"box edges must be > 0, got {b}")
    return b


def wrap(x, box) -> np.ndarray:
    """Wrap positions into [0, box) (strict upper bound: a position equal to the edge wraps to 0)."""
    b = as_box(box)
    y = np.asarray(x, dtype=float)
    y = y - np.floor(y / b) * b
    return np.where((y >= b) | (y < 0), 0.0, y)  # x slightly negative: x + b rounds to b


def minimum_image(d, box) -> np.ndarray:
    """Minimum-image version of difference vectors d (..., 3)."""
    b = as_box(box)
    d = np.asarray(d, dtype=float)
    return d - b * np.round(d / b)


# ----------------------------------------------------------------------------- parameters / state

@dataclass
class LinkerParams:
    """Linker model parameters (tags as in docs/model.md; docs/linkers.md).

    length            L_l, um [P 0.1]
    tolerance         dL, um [P 0.002]
    k_on, k_off       1/s [P 1e5, 0 during assembly]
    diffusion         D of a free linker, um^2/s; None -> kT/(3 pi eta L_l) [4C] (4.29 at 293 K)
    max_per_spot      bonds a spot may carry [4C default 1]
    angle_window      (phi0, dphi) in rad on the acute g1-g1 angle, or None = any angle [U, default None]
    require_different_filament  second spot on another filament [P]; False -> 4C rule (no shared
                      node: not the same or an adjacent element of the same filament)
    temperature, viscosity  for the default D [P 293 K, 1e-3 pN s/um^2]
    """

    length: float = 0.1
    tolerance: float = 0.002
    k_on: float = 1e5
    k_off: float = 0.0
    diffusion: float | None = None
    max_per_spot: int = 1
    angle_window: tuple | None = None
    require_different_filament: bool = True
    temperature: float = 293.0
    viscosity: float = 1e-3

    free_binding: str = "shell"

    def __post_init__(self):
        if self.free_binding not in ("shell", "sphere"):
            raise ValueError(f"free_binding must be 'shell' or 'sphere', got {self.free_binding!r}")
        if not self.length > 0:
            raise ValueError(f"length must be > 0, got {self.length}")
        if not 0 <= self.tolerance < self.length:
            raise ValueError(f"tolerance must be in [0, length), got {self.tolerance}")
        if self.k_on < 0 or self.k_off < 0:
            raise ValueError(f"rates must be >= 0, got k_on={self.k_on}, k_off={self.k_off}")
        if int(self.max_per_spot) < 1:
            raise ValueError(f"max_per_spot must be >= 1, got {self.max_per_spot}")
        if self.angle_window is not None:
            phi0, dphi = self.angle_window
            if dphi < 0:
                raise ValueError(f"angle_window dphi must be >= 0, got {dphi}")

    @property
    def kT(self) -> float:
        return KB * self.temperature

    @property
    def D(self) -> float:
        """Free-linker diffusion coefficient (um^2/s)."""
        if self.diffusion is not None:
            return float(self.diffusion)
        return self.kT / (3.0 * math.pi * self.viscosity * self.length)

    def p_on(self, dt) -> float:
        return -math.expm1(-self.k_on * dt)

    def p_off(self, dt) -> float:
        return -math.expm1(-self.k_off * dt)

    @property
    def free_shell(self):
        """Distance shell linker-spot for the first bond: [(L-dL)/2, (L+dL)/2] [4C]; with
        ``free_binding = "sphere"`` the whole ball [0, (L+dL)/2] [U, a variant to study counts]."""
        inner = 0.0 if self.free_binding == "sphere" else 0.5 * (self.length - self.tolerance)
        return inner, 0.5 * (self.length + self.tolerance)

    @property
    def single_shell(self):
        """Distance shell first spot - second spot: [L-dL, L+dL] [P]."""
        return self.length - self.tolerance, self.length + self.tolerance


@dataclass
class Linkers:
    """State of all linkers.

    position   (n, 3) free: wrapped into [0, box); bound: wrapped spot position / minimum-image midpoint
    state      (n,)   0 free, 1 singly, 2 doubly bound
    bonds      (n, 2) spot ids or -1; singly bound linkers use slot 0, slot 1 = -1
    bond_shift (n, 3) int, doubly bound only: spot_pos[bonds[:,1]] + bond_shift * box is the image of the
               2nd spot next to spot_pos[bonds[:,0]] (minimum image at birth), in the coordinates of
               the spot_pos passed to binding_pass at birth (constant for life if the caller's spot
               coordinates are continuous in time, i.e. unwrapped); 0 otherwise
    """

    position: np.ndarray
    state: np.ndarray
    bonds: np.ndarray
    bond_shift: np.ndarray

    @property
    def n(self) -> int:
        return int(self.state.shape[0])

    def __len__(self) -> int:
        return self.n

    def counts(self) -> tuple:
        """(free, singly, doubly) bound counts."""
        c = np.bincount(self.state, minlength=3)
        return int(c[0]), int(c[1]), int(c[2])

    def spot_occupancy(self, n_spots) -> np.ndarray:
        b = self.bonds[self.bonds >= 0]
        return np.bincount(b, minlength=n_spots).astype(np.int64)

    def copy(self) -> "Linkers":
        return Linkers(self.position.copy(), self.state.copy(), self.bonds.copy(), self.bond_shift.copy())

    def as_arrays(self) -> dict:
        return {"position": self.position, "state": self.state, "bonds": self.bonds,
                "bond_shift": self.bond_shift}

    @classmethod
    def from_arrays(cls, d) -> "Linkers":
        return cls(np.array(d["position"], dtype=float), np.array(d["state"], dtype=np.int8),
                   np.array(d["bonds"], dtype=np.int64), np.array(d["bond_shift"], dtype=np.int64))

    def check(self, n_spots=None):
        """Raise AssertionError if the state arrays are inconsistent."""
        st, b = self.state, self.bonds
        assert np.all((st >= 0) & (st <= 2))
        assert np.all((b[:, 0] >= 0) == (st >= 1)), "slot 0 used iff bound"
        assert np.all((b[:, 1] >= 0) == (st == 2)), "slot 1 used iff doubly bound"
        assert np.all(self.bond_shift[st != 2] == 0)
        if n_spots is not None:
            assert np.all(b < n_spots)


@dataclass
class BindEvent:
    """One binding event. new_state 1: bond to ``spot``; new_state 2: second bond to ``spot``, the
    first is ``other_spot``; the image of ``spot`` is spot_pos[spot] + shift * box."""

    linker: int
    spot: int
    new_state: int
    shift: np.ndarray = field(default_factory=lambda: np.zeros(3, dtype=np.int64))
    other_spot: int = -1


@dataclass
class UnbindEvent:
    """One unbinding event: the bond to ``spot`` dissolved; ``remaining`` is the spot still held
    (-1 if the linker is now free). old_state 2 -> delete the linker element."""

    linker: int
    spot: int
    old_state: int
    new_state: int
    remaining: int = -1


def empty_linkers(n) -> Linkers:
    return Linkers(np.zeros((n, 3)), np.zeros(n, dtype=np.int8), np.full((n, 2), -1, dtype=np.int64),
                   np.zeros((n, 3), dtype=np.int64))


def initial_linkers(n, box, rng) -> Linkers:
    """n free linkers, uniform in [0, box)^3 [P :278]."""
    b = as_box(box)
    lk = empty_linkers(int(n))
    lk.position = wrap(rng.random((int(n), 3)) * b, b)
    return lk


# ----------------------------------------------------------------------------- motion

def diffuse_free(linkers, D, dt, box, rng) -> np.ndarray:
    """Free linkers: position += N(0, 2 D dt) per coordinate (no truncation), wrapped into the box.

    Returns the (n, 3) displacement applied (0 for bound linkers), so callers can keep unwrapped
    bookkeeping (MSD). Draws exactly 3 * n_free normals (in linker order)."""
    disp = np.zeros_like(linkers.position)
    free = np.flatnonzero(linkers.state == FREE)
    if free.size == 0 or D == 0 or dt == 0:
        return disp
    if D < 0 or dt < 0:
        raise ValueError(f"D and dt must be >= 0, got D={D}, dt={dt}")
    disp[free] = rng.normal(0.0, math.sqrt(2.0 * D * dt), size=(free.size, 3))
    linkers.position[free] = wrap(linkers.position[free] + disp[free], box)
    return disp


def _midpoints(spot_pos, b1, b2, box):
    x1 = spot_pos[b1]
    return x1 + 0.5 * minimum_image(spot_pos[b2] - x1, box)


def follow_spots(linkers, spot_pos, box):
    """Bound linkers: singly -> on the (wrapped) spot; doubly -> wrapped minimum-image midpoint."""
    spot_pos = np.asarray(spot_pos, dtype=float)
    one = np.flatnonzero(linkers.state == SINGLE)
    if one.size:
        linkers.position[one] = wrap(spot_pos[linkers.bonds[one, 0]], box)
    two = np.flatnonzero(linkers.state == DOUBLE)
    if two.size:
        linkers.position[two] = wrap(_midpoints(spot_pos, linkers.bonds[two, 0], linkers.bonds[two, 1], box), box)


def crosslink_vectors(linkers, spot_pos, box):
    """(ids, d): doubly bound linker ids and their minimum-image spans spot2 - spot1 (n2, 3)."""
    two = np.flatnonzero(linkers.state == DOUBLE)
    spot_pos = np.asarray(spot_pos, dtype=float)
    d = minimum_image(spot_pos[linkers.bonds[two, 1]] - spot_pos[linkers.bonds[two, 0]], box)
    return two, d


def crosslink_topology(linkers, spots: Spots) -> dict:
    """Both ends of every doubly bound linker: linker id, spot, filament, element, xi (for output)."""
    two = np.flatnonzero(linkers.state == DOUBLE)
    out = {"linker": two}
    for k in (0, 1):
        sp = linkers.bonds[two, k]
        out[f"spot{k}"] = sp
        out[f"filament{k}"] = spots.filament[sp]
        out[f"element{k}"] = spots.element[sp]
        out[f"xi{k}"] = spots.xi[sp]
    out["shift"] = linkers.bond_shift[two]
    return out


# ----------------------------------------------------------------------------- binding

class _CellGrid:
    """Periodic cell list (numba, pipelines/network/_cells.py): cells of edge >= r_max."""

    def __init__(self, W, box, r_max):
        self.box = box
        self.W = W
        self.nc = _cells.grid_shape(box, r_max * (1 + 1e-8), W.shape[0])
        self.h = box / self.nc
        self.start, self.items = _cells.build_cells(W, self.h, self.nc)

    def candidates(self, centres, r_in, r_out):
        """(q, j) with minimum-image distance in a slightly padded [r_in, r_out] shell."""
        pad = 1e-9 * r_out + 1e-12
        return _cells.shell_pairs(np.ascontiguousarray(centres), self.W, self.box, self.h, self.nc,
                                  self.start, self.items, max(r_in - pad, 0.0), r_out + pad)


def _shell_pairs(search, centres, r_in, r_out, W, box):
    """(q, j): all centre/spot pairs with minimum-image distance in [r_in, r_out], sorted by (q, j)."""
    if centres.shape[0] == 0:
        e = np.zeros(0, dtype=np.int64)
        return e, e
    q, j = search.candidates(centres, r_in, r_out)
    # exact shell test with our own minimum-image distance
    d = np.linalg.norm(minimum_image(W[j] - centres[q], box), axis=1)
    keep = (d >= r_in) & (d <= r_out)
    q, j = q[keep], j[keep]
    order = np.lexsort((j, q))
    return q[order], j[order]


def _angle_ok(g1, a, c, window):
    """Acute angle between g1[a] and g1[c], folded into [0, pi/2], within phi0 +- dphi."""
    phi0, dphi = window
    u, v = g1[a], g1[c]
    cosang = np.abs(np.einsum("ij,ij->i", u, v)) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))
    ang = np.arccos(np.clip(cosang, 0.0, 1.0))
    return (ang >= phi0 - dphi - 1e-12) & (ang <= phi0 + dphi + 1e-12)


def binding_pass(linkers, spots: Spots, spot_pos, spot_g1, box, params: LinkerParams, dt, rng) -> list:
    """One binding pass (docs/model.md section 4 "Binding pass"); applies the events and returns them.

    spot_pos (n_spots, 3) current spot positions (wrapped or not); spot_g1 (n_spots, 3) first triad
    base vector at each spot (only used if params.angle_window is set; may be None otherwise).

    Rules: linkers (free or singly bound) in random order, at most one event per linker; candidate
    spots of a linker in random order, the first passing all tests is bound:
      free:   (L-dL)/2 <= |x_linker - x_spot| <= (L+dL)/2                      (minimum image)
      single: L-dL <= |x_spot1 - x_spot| <= L+dL, other filament (or 4C no-shared-node rule),
              angle window (if set)                                             (minimum image)
      both:   Bernoulli p_on = 1 - exp(-k_on dt) per candidate; spot capacity including claims made
              earlier in this pass; no second linker on the same spot pair.
    0 -> 1 moves the linker onto the spot; 1 -> 2 stores the 2nd spot and bond_shift and moves the
    linker to the minimum-image midpoint. Nothing (no search, no RNG draws) when k_on == 0.
    """
    if params.k_on <= 0 or dt <= 0 or linkers.n == 0:
        return []
    b = as_box(box)
    spot_pos = np.asarray(spot_pos, dtype=float)
    n_spots = spot_pos.shape[0]
    if n_spots != spots.n:
        raise ValueError(f"spot_pos has {n_spots} rows for {spots.n} spots")
    if n_spots == 0:
        return []
    if params.angle_window is not None and spot_g1 is None:
        raise ValueError("angle_window is set: spot_g1 is required")
    if np.any(b <= 2 * (params.length + params.tolerance)):
        raise ValueError(f"box {b} too small for minimum-image binding (need edges > 2 (L_l + dL))")
    p_on = params.p_on(dt)

    W = np.ascontiguousarray(wrap(spot_pos, b))
    r_max = max(params.free_shell[1], params.single_shell[1])
    search = _CellGrid(W, b, r_max)

    # --- static (order-independent) candidate pairs, vectorised
    free = np.flatnonzero(linkers.state == FREE)
    one = np.flatnonzero(linkers.state == SINGLE)
    r_in, r_out = params.free_shell
    qf, jf = _shell_pairs(search, wrap(linkers.position[free], b), r_in, r_out, W, b)
    lf = free[qf]
    first = linkers.bonds[one, 0]
    r_in, r_out = params.single_shell
    qs, js = _shell_pairs(search, W[first], r_in, r_out, W, b)
    ls, a = one[qs], first[qs]
    ok = np.ones(ls.size, dtype=bool)
    if params.require_different_filament:
        ok &= spots.filament[js] != spots.filament[a]
    else:  # 4C: candidate element shares no node with the bound one (same filament, |de| <= 1)
        ok &= ~((spots.filament[js] == spots.filament[a]) & (np.abs(spots.element[js] - spots.element[a]) <= 1))
    if params.angle_window is not None and ls.size:
        ok &= _angle_ok(np.asarray(spot_g1, dtype=float), a, js, params.angle_window)
    ls, js = ls[ok], js[ok]

    cand_l = np.concatenate([lf, ls])
    cand_s = np.concatenate([jf, js])
    if cand_l.size == 0:
        return []
    order = np.lexsort((cand_s, cand_l))
    cand_l, cand_s = cand_l[order], cand_s[order]
    uniq, start, cnt = np.unique(cand_l, return_index=True, return_counts=True)

    # --- sequential part: random linker order, random candidate order, dynamic tests
    occ = linkers.spot_occupancy(n_spots)
    cap = int(params.max_per_spot)
    pairs = None
    if cap > 1:
        two = linkers.state == DOUBLE
        pairs = set(map(tuple, np.sort(linkers.bonds[two], axis=1).tolist()))
    events = []
    for k in rng.permutation(uniq.size):
        i = int(uniq[k])
        cs = cand_s[start[k]:start[k] + cnt[k]]
        if cs.size > 1:
            cs = cs[rng.permutation(cs.size)]
        st = int(linkers.state[i])
        for c in cs.tolist():
            if p_on < 1.0 and not rng.random() < p_on:  # Bernoulli per candidate (4C: before the tests)
                continue
            if occ[c] >= cap:
                continue
            if st == FREE:
                occ[c] += 1
                linkers.state[i] = SINGLE
                linkers.bonds[i] = (c, -1)
                linkers.position[i] = W[c]
                events.append(BindEvent(i, c, SINGLE))
                break
            s1 = int(linkers.bonds[i, 0])
            if pairs is not None:
                key = (min(s1, c), max(s1, c))
                if key in pairs:
                    continue
                pairs.add(key)
            occ[c] += 1
            dvec = spot_pos[c] - spot_pos[s1]
            shift = -np.round(dvec / b).astype(np.int64)
            linkers.state[i] = DOUBLE
            linkers.bonds[i, 1] = c
            linkers.bond_shift[i] = shift
            linkers.position[i] = wrap(spot_pos[s1] + 0.5 * (dvec + shift * b), b)
            events.append(BindEvent(i, c, DOUBLE, shift.copy(), s1))
            break
    return events


# ----------------------------------------------------------------------------- unbinding

def unbinding_pass(linkers, params: LinkerParams, dt, rng, spot_pos=None, box=None) -> list:
    """Unbinding with p_off = 1 - exp(-k_off dt) per bond [4C]; skipped (no RNG draws) when k_off <= 1e-8.

    Singly bound: one draw -> free (stays where it is, on the spot). Doubly bound: its two bonds are
    tested in random order, at most one dissolves per step -> singly bound on the remaining spot (moved
    to slot 0). Draws, in linker order over bound linkers: singly 1 uniform; doubly 1 uniform for the
    order and 2 uniforms. If spot_pos and box are given, 2 -> 1 linkers are moved onto their spot.
    """
    if params.k_off <= 1e-8 or dt <= 0:
        return []
    p = params.p_off(dt)
    bound = np.flatnonzero(linkers.state > 0)
    if bound.size == 0:
        return []
    u = rng.random((bound.size, 3))  # fixed count per bound linker: [order, bond test 1, bond test 2]
    events = []
    for k, i in enumerate(bound.tolist()):
        st = int(linkers.state[i])
        if st == SINGLE:
            if u[k, 1] < p:
                c = int(linkers.bonds[i, 0])
                linkers.state[i] = FREE
                linkers.bonds[i] = -1
                events.append(UnbindEvent(i, c, SINGLE, FREE))
            continue
        slots = (0, 1) if u[k, 0] < 0.5 else (1, 0)
        for t, slot in enumerate(slots):
            if u[k, 1 + t] < p:
                gone, keep = int(linkers.bonds[i, slot]), int(linkers.bonds[i, 1 - slot])
                linkers.state[i] = SINGLE
                linkers.bonds[i] = (keep, -1)
                linkers.bond_shift[i] = 0
                if spot_pos is not None and box is not None:
                    linkers.position[i] = wrap(np.asarray(spot_pos, dtype=float)[keep], box)
                events.append(UnbindEvent(i, gone, DOUBLE, SINGLE, keep))
                break
    return events

"""A beam model: nodes, their DOFs and state, filaments made of HSR elements.

Node state (current and reference): position ``r`` (um) and tangent ``t`` (dimensionless,
d r/d s) for boundary nodes, a unit quaternion ``q`` (triad, material -> spatial) for every node.
Global DOFs: a boundary node has 9 ``[r, theta, t]``, a middle node 3 ``[theta]``; ``theta`` are
spatial rotation increments applied multiplicatively, ``q <- exp(theta) q``.
"""
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy.optimize import brentq

from beamfem import _rotations as rot
from beamfem import _rotations as V
from beamfem import quadrature
from beamfem.elements import _hsr_kernels as kern
from beamfem.elements import hsr


@dataclass
class Stiffness:
    """Cross-section stiffness: EA, GA2, GA3 (pN) and GIp, EI2, EI3 (pN um^2)."""
    EA: float
    GA2: float
    GA3: float
    GIp: float
    EI2: float
    EI3: float

    @classmethod
    def from_material(cls, E, G, A, I2, I3, Ip, shear_correction=1.0):
        """From Young's and shear moduli (pN/um^2) and section constants (um^2, um^4)."""
        return cls(E * A, shear_correction * G * A, shear_correction * G * A, G * Ip, E * I2, E * I3)

    @property
    def cf(self):
        return np.array([self.EA, self.GA2, self.GA3])

    @property
    def cm(self):
        return np.array([self.GIp, self.EI2, self.EI3])


@dataclass
class Filament:
    """A chain of HSR elements: element ids ``elements``, reference arc length at element starts."""
    elements: np.ndarray
    s_start: np.ndarray
    length: float


def triad_from_tangent(t):
    """Triad with g1 along t; g2 from the cross product with the global axis least parallel to t.

    ``t`` (3,) gives one triad (3, 3) with columns g1, g2, g3; ``t`` (n, 3) gives n of them."""
    t = np.asarray(t, float)
    g1 = t / np.sqrt((t * t).sum(axis=-1))[..., None]
    x, y, z = g1[..., 0], g1[..., 1], g1[..., 2]
    ax, ay, az = np.abs(x), np.abs(y), np.abs(z)
    zero = np.zeros_like(x)
    use_x = (ax <= ay) & (ax <= az)
    use_y = ~use_x & (ay <= az)
    # e_x x g1, e_y x g1 or e_z x g1
    u = np.where(use_x[..., None], np.stack([zero, -z, y], -1),
                 np.where(use_y[..., None], np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)))
    g2 = u / np.sqrt((u * u).sum(axis=-1))[..., None]
    a, b, c = g2[..., 0], g2[..., 1], g2[..., 2]
    g3 = np.stack([y * c - z * b, z * a - x * c, x * b - y * a], -1)
    return np.stack([g1, g2, g3], -1)


def element_boundaries(lengths):
    """The arc lengths (um) of the boundaries of consecutive elements of ``lengths`` (0 first, the
    sum last), or None if the lengths are equal (to 1e-9): the ``stations`` entry of a filament
    in ``BeamModel.from_polylines``."""
    l = np.asarray(lengths, float)
    if np.all(np.abs(l - l.mean()) <= 1e-9 * l.mean()):
        return None
    return np.concatenate([[0.0], np.cumsum(l)])


def _resample_polyline(points, n_elements, boundaries=None):
    """Node positions along a polyline and the unit directions there: element boundaries at equal
    arc length, or at the arc lengths ``boundaries`` (n_elements + 1, 0 first, the length last),
    each element's middle node halfway between its boundaries."""
    pts = np.asarray(points, float)
    seg = np.diff(pts, axis=0)
    seglen = np.linalg.norm(seg, axis=1)
    if np.any(seglen <= 0):
        raise ValueError("polyline has repeated points")
    cum = np.concatenate([[0.0], np.cumsum(seglen)])
    if boundaries is None:
        s = np.linspace(0.0, cum[-1], 2 * n_elements + 1)  # boundary and middle stations
    else:
        b = np.asarray(boundaries, float)
        if b.shape != (n_elements + 1,) or np.any(np.diff(b) <= 0) or b[0] != 0.0 or abs(b[-1] - cum[-1]) > 1e-9 * cum[-1]:
            raise ValueError(f"element boundaries must rise from 0 to the length {cum[-1]:g} um in "
                             f"{n_elements} steps, got {b.tolist()}")
        b = b.copy()
        b[-1] = cum[-1]
        s = np.empty(2 * n_elements + 1)
        s[0::2] = b
        s[1::2] = 0.5 * (b[:-1] + b[1:])
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    pos = pts[k] + ((s - cum[k]) / seglen[k])[:, None] * seg[k]
    dirs = seg[k] / seglen[k][:, None]
    # at an interior polyline vertex use the mean of the adjacent directions (C1 reference)
    at_vertex = np.isclose(s[:, None], cum[None, 1:-1], atol=1e-12 * cum[-1])
    for i, j in zip(*np.nonzero(at_vertex)):
        d = seg[j] / seglen[j] + seg[j + 1] / seglen[j + 1]
        dirs[i] = d / np.linalg.norm(d)
    return pos, dirs


@dataclass
class BeamModel:
    """Nodes, DOF numbering, HSR elements and filaments, with current and reference state."""
    node_r: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    node_t: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    node_q: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    node_boundary: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    node_dof: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    ndof: int = 0
    elements: hsr.HSRElements = None
    filaments: list = field(default_factory=list)
    reference: tuple = None  # (node_r, node_t, node_q) of the stress-free state

    # --- construction ----------------------------------------------------------------------

    @classmethod
    def from_polylines(cls, polylines, n_elements, stiffness, stations=None):
        """Filaments along polylines (um), ``n_elements`` each (int or list), one ``Stiffness``
        or a list of them.  Stress-free in this configuration.

        ``stations``: None (every filament in elements of equal length), or one entry per
        filament: None (equal lengths) or the arc lengths (um) of its element boundaries, 0 first
        and the filament's length last (``n_elements + 1`` increasing values)."""
        n_el = np.broadcast_to(np.asarray(n_elements, int), (len(polylines),))
        stiff = stiffness if isinstance(stiffness, (list, tuple)) else [stiffness] * len(polylines)
        stations = [None] * len(polylines) if stations is None else list(stations)
        r, t, g1, bnd, enodes, cf, cm, fils = [], [], [], [], [], [], [], []
        n_nodes = n_elems = 0
        for pts, ne, st, sb in zip(polylines, n_el, stiff, stations):
            if ne < 1:
                raise ValueError(f"elements must be >= 1, got {ne}")
            pos, dirs = _resample_polyline(pts, ne, sb)
            base = n_nodes
            boundary = np.arange(2 * ne + 1) % 2 == 0
            r.append(np.where(boundary[:, None], pos, np.nan))
            t.append(np.where(boundary[:, None], dirs, np.nan))
            g1.append(dirs)  # every node's triad has g1 along the reference tangent
            bnd.append(boundary)
            e = np.arange(ne)
            enodes.append(np.stack([base + 2 * e, base + 2 * e + 2, base + 2 * e + 1], axis=1))
            cf.append(np.broadcast_to(st.cf, (ne, 3)))
            cm.append(np.broadcast_to(st.cm, (ne, 3)))
            fils.append(np.arange(n_elems, n_elems + ne))
            n_nodes += 2 * ne + 1
            n_elems += ne
        join = (lambda parts, shape: np.concatenate(parts) if parts else np.zeros((0,) + shape))
        m = cls(join(r, (3,)), join(t, (3,)), rot.quats_from_rotmats(triad_from_tangent(join(g1, (3,)))),
                join(bnd, ()).astype(bool))
        m._number_dofs()
        enodes = join(enodes, (3,)).astype(np.int64)
        m.elements = hsr.build(m.node_r, m.node_t, m.node_q, enodes, m.element_dofs(enodes), join(cf, (3,)),
                               join(cm, (3,)))
        for els in fils:
            lens = m.elements.l[els]
            m.filaments.append(Filament(els, np.concatenate([[0.0], np.cumsum(lens)[:-1]]), float(lens.sum())))
        m.reference = (m.node_r.copy(), m.node_t.copy(), m.node_q.copy())
        return m

    def stations(self):
        """Per filament ``element_boundaries`` of its elements: ``from_polylines(...,
        stations=...)`` rebuilds this discretization."""
        return [element_boundaries(self.elements.l[fil.elements]) for fil in self.filaments]

    def _number_dofs(self):
        per_node = np.where(self.node_boundary, 9, 3)
        self.node_dof = np.concatenate([[0], np.cumsum(per_node)[:-1]]).astype(np.int64)
        self.ndof = int(per_node.sum())

    def node_field_dofs(self, node, fieldname):
        """Global DOFs (3,) of a node's field 'r', 'theta' or 't'."""
        if self.node_boundary[node]:
            off = {"r": 0, "theta": 3, "t": 6}[fieldname]
        elif fieldname == "theta":
            off = 0
        else:
            raise ValueError(f"node {node} is a middle node: it has no {fieldname!r} DOFs")
        return self.node_dof[node] + off + np.arange(3)

    def element_dofs(self, elem_nodes):
        """Global DOFs (ne, 21) of elements with nodes ``elem_nodes`` (ne, 3), in ``hsr.LAYOUT``
        order: a field's DOFs sit at its offset in the node's [r, theta, t] or [theta]."""
        elem_nodes = np.asarray(elem_nodes, np.int64).reshape(-1, 3)
        cols = []
        for fieldname, en in hsr.LAYOUT:
            nodes = elem_nodes[:, en]
            off = {"r": 0, "theta": 3, "t": 6}[fieldname] if fieldname != "theta" or en != 2 else 0
            if not np.all(self.node_boundary[nodes] == (en != 2)):
                raise ValueError("element nodes must be (boundary, boundary, middle)")
            cols.append(self.node_dof[nodes][:, None] + off + np.arange(3))
        return np.concatenate(cols, axis=1).astype(np.int64)

    # --- state -----------------------------------------------------------------------------

    def state(self):
        return self.node_r.copy(), self.node_t.copy(), self.node_q.copy()

    def set_state(self, state):
        self.node_r[:], self.node_t[:], self.node_q[:] = state  # (copies into the model's arrays)

    def apply_increment(self, du):
        """r += du_r, t += du_t, q <- exp(du_theta) q (multiplicative, spatial)."""
        _apply_increment(self, du)

    # --- evaluation ------------------------------------------------------------------------

    def evaluate(self, tangent=True, stresses=None):
        return self.elements.evaluate(self.node_r, self.node_t, self.node_q, tangent, stresses)

    def strains(self):
        return self.elements.strains(self.node_r, self.node_t, self.node_q)

    def stresses(self, strains):
        return self.elements.stresses(strains)

    def element_energies(self):
        return self.elements.energies(self.node_r, self.node_t, self.node_q)

    # --- arc-length lookup -----------------------------------------------------------------

    def locate(self, filament, s, tol=1e-9):
        """(element id, xi) of reference arc length ``s`` (um) along ``filament``.

        A point exactly on a node belongs to the element on its left (the right one at s = 0).
        """
        if not 0 <= filament < len(self.filaments):
            raise ValueError(f"filament {filament} does not exist (model has {len(self.filaments)})")
        fil = self.filaments[filament]
        if s < -tol * fil.length or s > fil.length * (1 + tol):
            raise ValueError(f"s = {s} is outside filament {filament} (length {fil.length:g} um)")
        k = min(max(int(np.searchsorted(fil.s_start, s, side="left")) - 1, 0), len(fil.elements) - 1)
        e = int(fil.elements[k])
        return e, self._xi_of_arclength(e, s - fil.s_start[k])

    def _xi_of_arclength(self, e, ds):
        """Invert the reference arc length inside element e (exact for straight elements: J = l / 2
        at the force points, to 1e-8 um + 1e-12 of l / 2)."""
        el = self.elements
        l = float(el.l[e])
        frac = min(max(ds / l, 0.0), 1.0)
        xi = 2.0 * frac - 1.0
        if all(abs(j - 0.5 * l) <= 1e-8 + 1e-12 * 0.5 * l for j in el.jf[e].tolist()):
            return xi
        x, *_ = _gather_ref(self, e)
        xg, wg = quadrature.rule("exact")

        def arclen(xe):
            xs = -1 + (xe + 1) * (xg + 1) / 2
            return (xe + 1) / 2 * sum(w * hsr.jacobian(x, l, t) for t, w in zip(xs, wg)) - ds

        if frac in (0.0, 1.0):
            return xi
        return brentq(arclen, -1.0, 1.0, xtol=1e-14)


def _gather_ref(model, e):
    r0, t0, q0 = model.reference
    return kern.gather(r0, t0, q0, model.elements.nodes[e])


def _apply_increment(model, du):
    _increment_kernel(model.node_r, model.node_t, model.node_q, model.node_boundary, model.node_dof,
                      np.ascontiguousarray(du, dtype=np.float64))


@njit(cache=True)
def _increment_kernel(node_r, node_t, node_q, boundary, node_dof, du):
    """End nodes (DOFs r, theta, t): r += du_r, t += du_t; every node q <- exp(du_theta) q / |.|
    in tuples (``beamfem._rotations``, tuple section: the operations of its array functions
    ``quat_from_rotvec`` / ``quat_mul``, so the same digits, with no small array per node); one
    pass, no index arrays."""
    for i in range(node_q.shape[0]):
        d = node_dof[i]
        if boundary[i]:
            for k in range(3):
                node_r[i, k] += du[d + k]
                node_t[i, k] += du[d + 6 + k]
            d += 3
        q = V.quat_mul_t(V.quat_exp((du[d], du[d + 1], du[d + 2])), node_q[i])
        n = np.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
        for k in range(4):
            node_q[i, k] = q[k] / n

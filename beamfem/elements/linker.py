"""Rigid-jointed linker beams (crosslinks) between binding spots inside HSR elements.

A crosslink couples the 21 DOFs of element A and the 21 of element B (42 in all; ``dofs``).  A
crosslink whose two spots sit at element ends (a node at the attachment point: ``|xi| = 1`` up to
``END_TOL``) depends only on the position and rotation of those two nodes (the Hermite centreline
at an end is the end node's position, the triad its triad), 12 DOFs: its vector and tangent are
gathered onto them (``dofmaps`` and ``evaluate`` give two groups, the general crosslinks and those
at nodes).  The other 30 columns hold zeros up to round-off, which kept in the pattern double its
stored entries and enter the factorization (docs/benchmarks.md section 27).  It is
created stress-free from the current geometry (reference length = current spot distance, end
triads = a triad with g1 along the linker, frozen relative to the spot triads: rigid joints), so
it transmits forces and moments.  Kernels: ``_link_kernels``.  Linker material (E, A, I, Ip) is not
given by the paper; the defaults are 4C test-deck values (docs/model.md section 1).
"""
from dataclasses import dataclass, field

import numpy as np

from beamfem import _rotations as rot
from beamfem.elements import _hsr_kernels as hk
from beamfem.elements import _link_kernels as lk
from beamfem.elements import hsr
from beamfem.model import Stiffness, triad_from_tangent

NAME = "linker"
NDOF = 42
# (field, element node) in local DOF order: element A's nodes (left, right, middle) are 0-2,
# element B's 3-5, each in the HSR element's order (``dofmaps`` stacks their DOFs the same way)
LAYOUT = hsr.LAYOUT + tuple((f, n + 3) for f, n in hsr.LAYOUT)
# a spot within END_TOL of an element end (in xi) counts as at the end node: the dropped columns
# then carry the other nodes' shape-function values at xi, ~END_TOL relative
END_TOL = 1e-12
# local DOFs (position, rotation) of the left (xi = -1) and the right (xi = +1) node among an
# element's 21 (``hsr.LAYOUT``)
_END_DOFS = {-1: np.arange(0, 6), 1: np.arange(9, 15)}
LINKER_DEFAULT = dict(E=1.3e9, nu=0.3, A=4.75e-6, I=4.49e-11, Ip=8.98e-11)  # 4C decks, pN um units


def default_stiffness(E=None, nu=None, A=None, I=None, Ip=None):
    p = {**LINKER_DEFAULT, **{k: v for k, v in dict(E=E, nu=nu, A=A, I=I, Ip=Ip).items() if v is not None}}
    return Stiffness.from_material(p["E"], p["E"] / (2 * (1 + p["nu"])), p["A"], p["I"], p["I"], p["Ip"])


@dataclass
class Crosslinks:
    """All crosslinks of a model: elements (n, 2), xi (n, 2), joint quaternions Q (n, 2, 4),
    periodic shift of spot b (n, 3, um), reference length L0 (n,, um); ``dofs`` (n, 42)."""
    model: object
    stiffness: Stiffness
    elem: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    xi: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    Q: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 4)))
    shift: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    L0: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def n(self):
        return len(self.L0)

    def groups(self):
        """(general, at_nodes, local): the indices of the crosslinks with a spot inside an element
        and of those with both spots at element ends, and for the latter their 12 local DOFs
        (n_at_nodes, 12) among the 42 (the end nodes' position and rotation)."""
        end = np.abs(np.abs(self.xi) - 1.0) <= END_TOL
        both = end.all(axis=1) if self.n else np.zeros(0, bool)
        at_nodes = np.nonzero(both)[0]
        side = np.sign(self.xi[at_nodes]).astype(np.int64)  # (k, 2): -1 left node, +1 right node
        local = np.empty((at_nodes.size, 12), np.int64)
        for s in (-1, 1):
            local[side[:, 0] == s, :6] = _END_DOFS[s]
            local[side[:, 1] == s, 6:] = _END_DOFS[s] + 21
        return np.nonzero(~both)[0], at_nodes, local

    def grouped(self, per_link):
        """A per-crosslink array (n, ...) split into the order of ``groups``: [general, at nodes]."""
        general, at_nodes, _ = self.groups()
        return [per_link[general], per_link[at_nodes]]

    @property
    def dofmaps(self):
        """[(n_general, 42), (n_at_nodes, 12)] global DOFs of the two groups (``groups``)."""
        d = self.model.elements.dofs
        full = np.hstack([d[self.elem[:, 0]], d[self.elem[:, 1]]]) if self.n else np.zeros((0, NDOF), np.int64)
        general, at_nodes, local = self.groups()
        return [full[general], np.take_along_axis(full[at_nodes], local, axis=1)]

    def spot(self, element, xi):
        """Current position and triad quaternion of a spot."""
        m = self.model
        x, q1, q2, q3 = hk.gather(m.node_r, m.node_t, m.node_q, m.elements.nodes[element])
        return lk.spot_state(x, q1, q2, q3, m.elements.l[element], xi)

    def add(self, spot_a, spot_b, shift=(0.0, 0.0, 0.0)):
        """Create a stress-free crosslink between spots (element, xi); shift: image of spot b (um)."""
        pa, qa = self.spot(*spot_a)
        pb, qb = self.spot(*spot_b)
        d = pb + np.asarray(shift, float) - pa
        L0 = float(np.linalg.norm(d))
        if L0 <= 0:
            raise ValueError("crosslink spots coincide")
        ql = rot.quat_from_rotmat(triad_from_tangent(d))
        Q = np.array([lk.joint_rotation(qa, ql), lk.joint_rotation(qb, ql)])
        self.elem = np.vstack([self.elem, [[spot_a[0], spot_b[0]]]]).astype(np.int64)
        self.xi = np.vstack([self.xi, [[spot_a[1], spot_b[1]]]])
        self.Q = np.concatenate([self.Q, Q[None]])
        self.shift = np.vstack([self.shift, np.asarray(shift, float)[None]])
        self.L0 = np.append(self.L0, L0)
        return self.n - 1

    def remove(self, index):
        keep = np.arange(self.n) != index
        self.elem, self.xi, self.Q, self.shift, self.L0 = (a[keep] for a in (self.elem, self.xi, self.Q, self.shift, self.L0))

    def _args(self, which=slice(None)):
        m = self.model
        return (m.node_r, m.node_t, m.node_q, m.elements.nodes, m.elements.l, self.elem[which], self.xi[which],
                self.Q[which], self.shift[which], self.L0[which], self.stiffness.cf, self.stiffness.cm)

    def end_nodes(self, at_nodes):
        """(k, 2) nodes of the spots of crosslinks ``at_nodes`` (both spots at element ends): the
        element's left node at xi = -1, its right node at +1."""
        ends = np.where(self.xi[at_nodes] > 0.0, 1, 0)
        return np.ascontiguousarray(self.model.elements.nodes[self.elem[at_nodes], ends], dtype=np.int64)

    def evaluate(self, tangent=True, stresses=None):
        """Vectors and tangents of the two groups of ``dofmaps``: (n_general, 42) and
        (n_general, 42, 42), (n_at_nodes, 12) and (n_at_nodes, 12, 12) (BrownianProblem extra);
        with ``stresses`` (``stresses()``'s layout) the tangents use them (``beamfem.mixed``).
        The general ones by ``evaluate_links``, those at nodes by ``evaluate_links_at_nodes``
        (their 12 DOFs alone)."""
        general, at_nodes, _ = self.groups()
        mixed = tangent and stresses is not None
        if mixed:
            res, kt = lk.evaluate_links_mixed(*self._args(general), *(s[general] for s in stresses))
        else:
            res, kt = lk.evaluate_links(*self._args(general), tangent)
        m = self.model
        if at_nodes.size:
            sub = (np.ascontiguousarray(self.Q[at_nodes]), np.ascontiguousarray(self.shift[at_nodes]),
                   self.L0[at_nodes])
            rn, kn = lk.evaluate_links_at_nodes(m.node_r, m.node_q, self.end_nodes(at_nodes), *sub, self.stiffness.cf,
                                                self.stiffness.cm, tangent,
                                                *((s[at_nodes] for s in stresses) if mixed else ()))
        else:  # (no compilation of that kernel for scenes that never put a crosslink at nodes)
            rn, kn = np.zeros((0, 12)), np.zeros((0, 12, 12))
        if not tangent:
            return [res, rn], None
        return [res, rn], [kt, kn]

    def strains(self):
        """(R(Psi/2)^T rho = Gamma + E1 (n, 3), K = Psi / L0 (n, 3)) at each linker's midpoint."""
        return lk.link_strains_all(*self._args()[:10])

    def stresses(self, strains):
        """(F = C_F Gamma (n, 3) in pN, M = C_M K (n, 3) in pN um)."""
        G, K = strains
        return self.stiffness.cf * (G - np.array([1.0, 0.0, 0.0])), self.stiffness.cm * K

    def forces(self):
        """Energy (n,, pN um) and material force (n, 3) = (axial N, Q2, Q3) in pN of every linker."""
        return lk.link_forces(*self._args())

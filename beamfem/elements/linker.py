"""Rigid-jointed linker beams (crosslinks) between binding spots inside HSR elements.

A crosslink couples the 21 DOFs of element A and the 21 of element B (42 in all; ``dofs``).  It is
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

    @property
    def dofmaps(self):
        d = self.model.elements.dofs
        return [np.hstack([d[self.elem[:, 0]], d[self.elem[:, 1]]]) if self.n else np.zeros((0, NDOF), np.int64)]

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

    def _args(self):
        m = self.model
        return (m.node_r, m.node_t, m.node_q, m.elements.nodes, m.elements.l, self.elem, self.xi, self.Q,
                self.shift, self.L0, self.stiffness.cf, self.stiffness.cm)

    def evaluate(self, tangent=True, stresses=None):
        """Element vectors (n, 42) and tangents (n, 42, 42) for ``dofmaps`` (BrownianProblem extra);
        with ``stresses`` (``stresses()``'s layout) the tangents use them (``beamfem.mixed``)."""
        if tangent and stresses is not None:
            res, kt = lk.evaluate_links_mixed(*self._args(), *stresses)
        else:
            res, kt = lk.evaluate_links(*self._args(), tangent)
        return [res], ([kt] if tangent else None)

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

"""Hermitian Simo-Reissner beam element (HSR; Meier, Grill, Wall, Popp, IJSS 2018).

Nodes: two boundary nodes (position r, rotation, tangent t: 9 DOFs each) and one middle node
(rotation only: 3 DOFs), 21 DOFs per element.  The centreline is a C1 cubic Hermite curve, the
triad field a Crisfield-Jelenic interpolation of nodal triads about the middle node.  Axial,
shear, torsion and bending are all present; force terms are integrated with 3-point Lobatto
(locking-free at actin slenderness), moment terms with 3-point Gauss.

The numerics live in ``_hsr_kernels`` (numba, contiguous arrays of all elements of this type);
this module declares the DOF layout and builds the reference (stress-free) data.
"""
from dataclasses import dataclass

import numpy as np

from beamfem.elements import _hsr_kernels as kern
from beamfem.quadrature import rule

NAME = "hsr"
NDOF = kern.NDOF
# (field, element node) in local DOF order; element nodes are (left, right, middle)
LAYOUT = (("r", 0), ("theta", 0), ("t", 0), ("r", 1), ("theta", 1), ("t", 1), ("theta", 2))
# DOF fields carried by a node by role: boundary nodes [r, theta, t], the middle node [theta]
NODE_FIELDS = {"boundary": ("r", "theta", "t"), "middle": ("theta",)}


@dataclass
class HSRElements:
    """All HSR elements of a model, as contiguous arrays (ne = number of elements).

    nodes (ne, 3) int: global node ids (left, right, middle); dofs (ne, 21) int: global DOFs in
    ``LAYOUT`` order; l (ne,) reference length, um; jf, jm (ne, 3): reference Jacobians ds/dxi at
    force and moment points; g0, k0 (ne, 3, 3): reference strains; cf (ne, 3) = (EA, GA2, GA3),
    pN; cm (ne, 3) = (G Ip, EI2, EI3), pN um^2.
    """
    nodes: np.ndarray
    dofs: np.ndarray
    l: np.ndarray
    jf: np.ndarray
    jm: np.ndarray
    g0: np.ndarray
    k0: np.ndarray
    cf: np.ndarray
    cm: np.ndarray

    @property
    def n(self):
        return self.nodes.shape[0]

    def args(self):
        return (self.nodes, self.l, self.jf, self.jm, self.g0, self.k0, self.cf, self.cm)

    def evaluate(self, node_r, node_t, node_q, tangent=True, stresses=None):
        """Element residuals (ne, 21) and tangents (ne, 21, 21) at the given nodal state; with
        ``stresses`` (``stresses()``'s layout) the tangents use them instead of those of the
        strains (the mixed-integration-point Newton, ``beamfem.mixed``)."""
        if tangent and stresses is not None:
            return kern.evaluate_mixed_all(node_r, node_t, node_q, *self.args(), *stresses)
        return kern.evaluate_all(node_r, node_t, node_q, *self.args(), tangent)

    def strains(self, node_r, node_t, node_q):
        """(Gamma (ne, 3, 3) at the 3 force points, K (ne, 3, 3) at the 3 moment points)."""
        return kern.strains_all(node_r, node_t, node_q, self.nodes, self.l, self.jf, self.jm)

    def stresses(self, strains):
        """Stress resultants of strains: (C_F (Gamma - Gamma_0) in pN, C_M (K - K_0) in pN um)."""
        G, K = strains
        return self.cf[:, None, :] * (G - self.g0), self.cm[:, None, :] * (K - self.k0)

    def energies(self, node_r, node_t, node_q):
        """Elastic energy (ne, 4): axial, shear, torsion, bending, pN um (= aJ), with the residual's
        quadrature over the strains of ``strains``:

            U_axial = sum_g W_g J_g C_F1 dGamma_1^2 / 2,   U_shear = sum_g W_g J_g (C_F2 dGamma_2^2 + C_F3 dGamma_3^2) / 2
            U_torsion = sum_g W_g J_g C_M1 dK_1^2 / 2,     U_bending = sum_g W_g J_g (C_M2 dK_2^2 + C_M3 dK_3^2) / 2

        (dGamma = Gamma - Gamma_0 at the 3 Lobatto force points, weights WF; dK = K - K_0 at the 3
        Gauss moment points, WM).  The strains come from the residual's tuple-arithmetic kernel,
        ~7x faster than the same sums in small arrays (``tests/oracles.py``: ``energy_parts``,
        docs/benchmarks.md section 4)."""
        G, K = self.strains(node_r, node_t, node_q)
        wf = (0.5 * kern.WF) * self.jf  # (ne, 3)
        wm = (0.5 * kern.WM) * self.jm
        fG = self.cf[:, None, :] * (G - self.g0) ** 2  # (ne, 3 points, 3 components)
        fK = self.cm[:, None, :] * (K - self.k0) ** 2
        out = np.empty((self.n, 4))
        out[:, 0] = np.einsum("ep,ep->e", wf, fG[:, :, 0])
        out[:, 1] = np.einsum("ep,ep->e", wf, fG[:, :, 1] + fG[:, :, 2])
        out[:, 2] = np.einsum("ep,ep->e", wm, fK[:, :, 0])
        out[:, 3] = np.einsum("ep,ep->e", wm, fK[:, :, 1] + fK[:, :, 2])
        return out


def hermite_length(x12, tol=1e-14, max_iter=50):
    """Reference length l solving l = arc length of the Hermite curve built with l (fixed point)."""
    xg, wg = rule("exact")
    chord = np.linalg.norm(x12[6:9] - x12[0:3])
    l = chord
    # the round-off of the arc-length sum is that of the positions (um), not of the chord: a short
    # straight element far from the origin may oscillate above tol * chord at that floor
    floor = 64 * np.finfo(float).eps * max(np.abs(x12[0:3]).max(), np.abs(x12[6:9]).max(), chord)
    for _ in range(max_iter):
        ln = sum(w * np.linalg.norm(kern.centreline(x12, l, kern.hermite_d(x))) for x, w in zip(xg, wg))
        change = abs(ln - l)
        if change <= tol * chord:
            return ln
        l = ln
    if change <= floor:
        return ln
    raise ValueError(f"reference element length did not converge (chord {chord:g} um): element too curved")


def jacobian(x12, l, xi):
    """ds/dxi of the reference Hermite curve at xi."""
    return float(np.linalg.norm(kern.centreline(x12, l, kern.hermite_d(xi))))


def build(node_r, node_t, node_q, elem_nodes, elem_dofs, cf, cm):
    """Reference data of HSR elements from the stress-free nodal state.

    A straight element with unit tangents along its chord c has r(xi) linear: l = |c| and
    J = l / 2 exactly.  A curved one gets l from ``hermite_length`` and J = |r'(xi)| at the
    points.  Gamma_0 and K_0 are the strains of the stress-free state in the residual's own
    kernel (``_hsr_kernels.strains_all``), so that state's residual is zero to the last bit."""
    elem_nodes = np.ascontiguousarray(elem_nodes, dtype=np.int64)
    ne = len(elem_nodes)
    chord = node_r[elem_nodes[:, 1]] - node_r[elem_nodes[:, 0]]
    c = np.sqrt(np.einsum("ij,ij->i", chord, chord))
    unit = chord / np.where(c > 0, c, 1.0)[:, None]
    off = np.maximum(np.abs(node_t[elem_nodes[:, 0]] - unit).max(axis=1, initial=0.0),
                     np.abs(node_t[elem_nodes[:, 1]] - unit).max(axis=1, initial=0.0))
    straight = (c > 0) & (off <= 1e-14)
    l = c.copy()
    jf = np.repeat(0.5 * c[:, None], 3, axis=1)
    jm = jf.copy()
    for e in np.nonzero(~straight)[0]:
        x, _, _, _ = kern.gather(node_r, node_t, node_q, elem_nodes[e])
        l[e] = hermite_length(x)
        jf[e] = [jacobian(x, l[e], xi) for xi in kern.XF]
        jm[e] = [jacobian(x, l[e], xi) for xi in kern.XM]
    g0, k0 = kern.strains_all(node_r, node_t, node_q, elem_nodes, l, jf, jm) if ne else (
        np.empty((0, 3, 3)), np.empty((0, 3, 3)))
    return HSRElements(elem_nodes, np.ascontiguousarray(elem_dofs, dtype=np.int64).reshape(ne, NDOF), l, jf, jm,
                       g0, k0, np.ascontiguousarray(cf, dtype=float).reshape(ne, 3),
                       np.ascontiguousarray(cm, dtype=float).reshape(ne, 3))

"""Dead point loads at any arc length and nodal supports.

A point force f at element parameter xi does the virtual work ``f . dr(xi)``, so it enters the
element's position and tangent DOFs through the Hermite shape functions:
``F_r1 = N1 f, F_t1 = l/2 N2 f, F_r2 = N3 f, F_t2 = l/2 N4 f`` (no load stiffness: r is linear in
the DOFs).  A spatial point moment m does ``m . dtheta(xi)`` with the generalised interpolation
``dtheta(xi) = Itilde(xi) [dtheta_1, dtheta_2, dtheta_3]``, which depends on the triads, so a dead
moment inside an element has a (non-symmetric) load stiffness; at a node Itilde is the identity
on that node's rotation and the stiffness vanishes.
"""
from dataclasses import dataclass

import numpy as np

from beamfem.elements import _hsr_kernels as kern

SUPPORT_KINDS = ("clamped", "pinned")


@dataclass
class PointLoad:
    """Dead force (pN) and moment (pN um) at parameter ``xi`` of element ``element``."""
    element: int
    xi: float
    force: np.ndarray
    moment: np.ndarray

    @classmethod
    def at(cls, model, filament, s, force=None, moment=None):
        e, xi = model.locate(filament, s)
        f = np.zeros(3) if force is None else np.asarray(force, float)
        m = np.zeros(3) if moment is None else np.asarray(moment, float)
        return cls(e, xi, f, m)


def shape_matrix(model, e, xi):
    """H (3, 12): r(xi) = H [r1, t1, r2, t2] (the matrix that spreads a point force)."""
    n = kern.hermite(xi)
    h = 0.5 * model.elements.l[e]
    H = np.zeros((3, 12))
    for k, c in enumerate((n[0], h * n[1], n[2], h * n[3])):
        H[0, 3 * k], H[1, 3 * k + 1], H[2, 3 * k + 2] = c, c, c
    return H


def _position_dofs(model, e):
    d = model.elements.dofs[e]
    return np.concatenate([d[kern.R1:kern.R1 + 3], d[kern.T1:kern.T1 + 3],
                           d[kern.R2:kern.R2 + 3], d[kern.T2:kern.T2 + 3]])


def _rotation_dofs(model, e):
    d = model.elements.dofs[e]
    return np.concatenate([d[kern.TH1:kern.TH1 + 3], d[kern.TH2:kern.TH2 + 3], d[kern.TH3:kern.TH3 + 3]])


def _element_quats(model, e):
    n = model.elements.nodes[e]
    return model.node_q[n[0]], model.node_q[n[1]], model.node_q[n[2]]


def external_forces(model, loads, factor=1.0, stiffness=True):
    """External force vector (ndof,) and the load stiffness blocks [(dofs (9,), K (9, 9))].

    The stiffness is d f_ext / d u (to be subtracted from the internal tangent); stiffness=False
    skips it (returns []).  An element's DOFs are distinct, so ``f[dofs] += v`` accumulates as
    ``np.add.at`` would (loads on the same element add up, one load after the other).
    """
    f = np.zeros(model.ndof)
    stiff = []
    for ld in loads:
        if np.any(ld.force):
            f[_position_dofs(model, ld.element)] += factor * shape_matrix(model, ld.element, ld.xi).T @ ld.force
        if np.any(ld.moment):
            q1, q2, q3 = _element_quats(model, ld.element)
            m = factor * ld.moment
            rd = _rotation_dofs(model, ld.element)
            f[rd] += kern.moment_load(q1, q2, q3, ld.xi, m)
            if stiffness and abs(abs(ld.xi) - 1.0) > 1e-14:
                stiff.append((rd, kern.moment_load_tangent(q1, q2, q3, ld.xi, m)))
    return f, stiff


def support_mask(model, supports):
    """Fixed-DOF mask from supports [(filament, s, kind)]; s must sit on a boundary node."""
    fixed = np.zeros(model.ndof, bool)
    for fil, s, kind in supports:
        if kind not in SUPPORT_KINDS:
            raise ValueError(f"support kind {kind!r} unknown; choose from {SUPPORT_KINDS}")
        node = node_at(model, fil, s)
        # a clamp fixes the cross-section (r, theta); the nodal tangent t stays free: its length is
        # the axial strain and its direction differs from g1 by the shear angle
        fields = ("r", "theta") if kind == "clamped" else ("r",)
        for fld in fields:
            fixed[model.node_field_dofs(node, fld)] = True
    return fixed


def node_at(model, filament, s, tol=1e-9):
    """Boundary node at reference arc length s of a filament (error if s is not on a node)."""
    e, xi = model.locate(filament, s)
    if abs(xi + 1.0) < tol:
        return int(model.elements.nodes[e, 0])
    if abs(xi - 1.0) < tol:
        return int(model.elements.nodes[e, 1])
    raise ValueError(f"s = {s} on filament {filament} is not at a node: supports act at nodes "
                     f"(element boundaries at s = {list(np.round(model.filaments[filament].s_start, 9))} ...)")

"""Viscous drag and thermal noise of filaments in a quiescent fluid: swappable modules.

``ViscousDrag`` and ``ThermalNoise`` act on the HSR elements of a ``BeamModel`` (kernels in
``_drag_kernels``).  Both use the 4-point Gauss rule (``quadrature.rule('damping')``) so that the
discrete fluctuation-dissipation relation ``E[F F^T] = (2 kT/dt) C_h`` holds.

Coefficients per unit length (Howard's slender cylinder, as 4C ``cylinder_geometry_approx``):
``gamma_par = 2 pi eta``, ``gamma_perp = 4 pi eta`` (pN s/um^2) and about the axis
``gamma_rot = 4 pi eta r^2`` (pN s), r the drag radius (um), eta in pN s/um^2 (1e-3 Pa s = 1e-3).
"""
from dataclasses import dataclass

import numpy as np

from beamfem import _drag_kernels as dk
from beamfem.elements import _hsr_kernels as hk
from beamfem.elements import hsr


@dataclass(frozen=True)
class DragCoefficients:
    """gamma_par, gamma_perp (pN s/um^2) and gamma_rot (pN s)."""
    gamma_par: float
    gamma_perp: float
    gamma_rot: float

    @classmethod
    def cylinder(cls, eta, radius, spin_factor=1.0):
        """Slender-cylinder drag; ``spin_factor`` multiplies gamma_rot (see ``SPIN_FACTOR_DEFAULT``)."""
        return cls(2.0 * np.pi * eta, 4.0 * np.pi * eta, spin_factor * 4.0 * np.pi * eta * radius ** 2)


# The spin about the filament axis is an exact zero-energy mode of an isotropic section (also of
# the discrete HSR element), resisted only by gamma_rot = 7.6e-8 pN s; away from equilibrium the
# Newton iterates then spin by radians and fail.  gamma_rot is raised 1e4-fold (spin relaxation
# still < 0.04 s, no effect on statics, spot positions or g1): Brownian steps then converge
# without halvings (Newton iterations and CPU time by spin factor: benchmarks/bench_brownian.py,
# docs/benchmarks.md section 5).  A deviation from 4C, configurable ("fluid.spin_drag_factor").
SPIN_FACTOR_DEFAULT = 1e4


def damping_jacobians(model):
    """Reference ds/dxi at the 4 damping Gauss points of every element (ne, 4)."""
    r0, t0, q0 = model.reference
    out = np.empty((model.elements.n, 4))
    for e in range(model.elements.n):
        x, *_ = hk.gather(r0, t0, q0, model.elements.nodes[e])
        out[e] = [hsr.jacobian(x, model.elements.l[e], xi) for xi in dk.XD]
    return out


def position_dofmap(model):
    """Global DOFs (ne, 12) of [r1, t1, r2, t2] of every element."""
    d = model.elements.dofs
    return np.hstack([d[:, hk.R1:hk.R1 + 3], d[:, hk.T1:hk.T1 + 3], d[:, hk.R2:hk.R2 + 3], d[:, hk.T2:hk.T2 + 3]])


def rotation_dofmap(model):
    """Global rotation DOFs (nn, 3) of every node."""
    off = np.where(model.node_boundary, 3, 0)
    return (model.node_dof + off)[:, None] + np.arange(3)


def spin_coefficients(model, gamma_rot):
    """c_i = gamma_rot int L_i ds: l/6 per adjacent element (boundary nodes), 2l/3 (middle nodes)."""
    c = np.zeros(len(model.node_q))
    el = model.elements
    np.add.at(c, el.nodes[:, 0], el.l / 6.0)
    np.add.at(c, el.nodes[:, 1], el.l / 6.0)
    np.add.at(c, el.nodes[:, 2], 2.0 * el.l / 3.0)
    return gamma_rot * c


class ViscousDrag:
    """Anisotropic translational drag (consistent, Gauss 4) and lumped spin drag (backward Euler)."""

    def __init__(self, model, coefficients):
        self.model = model
        self.c = coefficients
        self.jd = damping_jacobians(model)
        self.dofmaps = [position_dofmap(model), rotation_dofmap(model)]
        self.spin = spin_coefficients(model, coefficients.gamma_rot)

    def evaluate(self, previous, dt, tangent=True):
        """Element force vectors and tangent blocks for ``dofmaps``; previous = model state at t_n."""
        m = self.model
        rn, tn, qn = previous
        ft, kt = dk.translational_drag_all(m.node_r, m.node_t, rn, tn, m.elements.nodes, m.elements.l,
                                           self.jd, self.c.gamma_par, self.c.gamma_perp, dt, tangent)
        fr, kr = dk.rotational_drag_all(m.node_q, qn, self.spin, dt, tangent)
        return [ft, fr], ([kt, kr] if tangent else None)

    def damping_matrix_blocks(self):
        """Element damping matrices C_h (ne, 12, 12) at the current state (for the FDR test)."""
        m = self.model
        return np.array([dk.damping_matrix(dk.gather_x(m.node_r, m.node_t, m.elements.nodes[e]),
                                           m.elements.l[e], self.jd[e], self.c.gamma_par, self.c.gamma_perp)
                         for e in range(m.elements.n)])


class ThermalNoise:
    """Gauss-point white noise: 3 normals per damping Gauss point per element, std sqrt(2 kT/dt).

    No rotational noise (as 4C): the spin about the axis is damped but not thermalised.
    """

    def __init__(self, model, coefficients, kT):
        self.model = model
        self.c = coefficients
        self.kT = float(kT)
        self.jd = damping_jacobians(model)
        self.dofmap = position_dofmap(model)

    def draw(self, rng):
        """Standard normals (ne, 4, 3) for one base time step."""
        return rng.standard_normal((self.model.elements.n, 4, 3))

    def element_forces(self, normals, dt):
        """Nodal thermal forces (ne, 12) for the given normals and step dt (pN)."""
        m = self.model
        xi = normals * np.sqrt(2.0 * self.kT / dt)
        return dk.thermal_forces_all(m.node_r, m.node_t, m.elements.nodes, m.elements.l, self.jd,
                                     self.c.gamma_par, self.c.gamma_perp, xi)

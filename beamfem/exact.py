r"""Reference solutions for verifying the beam finite-element code.

Independent of the element implementation: numpy / scipy only.  Every
function is a closed form, an elliptic-integral solution or a tightly
converged boundary-value solve, and states its equations in its docstring.

Conventions
-----------
* Planar problems live in the (x, y) plane; the undeformed beam runs from
  s = 0 (clamped) to s = L along +x.  ``theta(s)`` is the rotation of the
  cross-section (= tangent angle for a shear-rigid beam), counter-clockwise.
* Stiffnesses: ``EI`` bending, ``EA`` axial, ``GA`` shear (any shear
  correction factor is already in ``GA``), ``GIp`` torsional.
* Units are arbitrary but consistent.

Contents
--------
Large deformation
    :func:`cantilever_tip_load`   elastica / Reissner beam, dead tip force
    :func:`cantilever_end_moment` pure bending into a circular arc
Stability
    :func:`euler_buckling_load`
Linear (small deflection)
    :func:`euler_bernoulli_cantilever`, :func:`timoshenko_cantilever`,
    :func:`axial_stiffness`, :func:`torsional_stiffness`,
    :func:`cantilever_natural_frequencies`
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy import integrate, optimize, special

__all__ = [
    "ElasticaSolution",
    "cantilever_tip_load",
    "cantilever_end_moment",
    "euler_buckling_load",
    "euler_bernoulli_cantilever",
    "timoshenko_cantilever",
    "axial_stiffness",
    "torsional_stiffness",
    "cantilever_natural_frequencies",
]


# ---------------------------------------------------------------------------
# Large-deflection cantilever under a dead tip force
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class ElasticaSolution:
    """Deformed configuration of a planar cantilever.

    Attributes
    ----------
    x_tip, y_tip, theta_tip : float
        Tip position (deformed coordinates, not displacements) and rotation.
    s, x, y, theta : ndarray
        The shape sampled at ``n_out`` equally spaced arc-length points
        (``s`` is the *reference* arc length, 0..L).
    shape : callable
        ``shape(s) -> (x, y, theta)`` for arbitrary ``s`` in [0, L]
        (array in, arrays out).
    method : str
        ``"elliptic"`` or ``"bvp"``.
    """

    x_tip: float
    y_tip: float
    theta_tip: float
    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    shape: Callable = field(repr=False)
    method: str = "elliptic"

    @property
    def tip(self) -> tuple[float, float]:
        """Tip position ``(x_tip, y_tip)``."""
        return (self.x_tip, self.y_tip)

    @property
    def tip_displacement(self) -> tuple[float, float]:
        """Tip displacement ``(x_tip - L, y_tip)``."""
        return (self.x_tip - self.s[-1], self.y_tip)


def cantilever_tip_load(P, L, EI, EA=np.inf, GA=np.inf, n_out=101,
                        method="auto", tol=1e-10):
    r"""Planar cantilever, clamped at s = 0 along +x, dead tip force P along +y.

    The force keeps its direction (+y) during deformation; the internal
    force resultant is therefore constant, :math:`\mathbf n = (0, P)`.

    **Inextensible, shear-rigid (elastica)**, ``EA = GA = inf``:
    moment balance :math:`EI\,\theta'' + P\cos\theta = 0`,
    :math:`\theta(0)=0`, :math:`\theta'(L)=0`.  With
    :math:`\lambda=\sqrt{P/EI}`, the first integral gives
    :math:`EI\,\theta'^2/2 = P(\sin\theta_L - \sin\theta)`.  Substituting
    :math:`\sin(\pi/4+\theta/2) = p\sin\varphi`,
    :math:`p = \sin(\pi/4+\theta_L/2)`, :math:`m = p^2`
    (Bisshopp & Drucker 1945; Mattiasson 1981):

    .. math::

        \lambda L &= K(m) - F(\varphi_0, m), \qquad
            \sin\varphi_0 = 1/(p\sqrt 2) \\
        \varphi(s) &= \mathrm{am}\bigl(F(\varphi_0,m) + \lambda s,\ m\bigr) \\
        \theta(s) &= 2\arcsin\bigl(p\sin\varphi\bigr) - \pi/2 \\
        x(s) &= \tfrac{2p}{\lambda}(\cos\varphi_0 - \cos\varphi) \\
        y(s) &= s - \tfrac{2}{\lambda}\bigl(E(\varphi,m) - E(\varphi_0,m)\bigr)

    so the tip is :math:`x_L = 2p\cos\varphi_0/\lambda`,
    :math:`y_L = L - 2\,(E(m) - E(\varphi_0, m))/\lambda`.  The first
    equation is solved for :math:`\theta_L\in(0,\pi/2)` with ``brentq`` to
    machine precision (this is the primary, fundamental branch).

    **Reissner beam (extensible, shearable)**, finite ``EA`` and/or ``GA``:
    with rotation :math:`\Lambda(\theta)`, material strains
    :math:`\Gamma = (\varepsilon, \gamma) = \Lambda^T\mathbf n /(EA, GA)
    = (P\sin\theta/EA,\ P\cos\theta/GA)`, centreline
    :math:`\mathbf r' = \Lambda(\mathbf e_1 + \Gamma)`, i.e.

    .. math::

        x' &= (1+\varepsilon)\cos\theta - \gamma\sin\theta, \qquad
        y' = (1+\varepsilon)\sin\theta + \gamma\cos\theta, \\
        EI\,\theta'' &+ (\mathbf r'\times\mathbf n)_z = 0
            \;\Leftrightarrow\; EI\,\theta'' + P\,x' = 0,

    with :math:`\theta(0)=0,\ x(0)=y(0)=0,\ \theta'(L)=0`.  Solved with
    :func:`scipy.integrate.solve_bvp` on t = s/L (state
    :math:`\theta, \theta', x, y`), starting from the elastica shape, with
    collocation tolerance ``tol`` (default 1e-10) and ``bc_tol = 1e-12``.
    With these settings the tip agrees with the elliptic solution to
    ~1e-14 for :math:`PL^2/EI \le 10` (a few thousand mesh nodes);
    ``tol`` much below 1e-11 runs into round-off and the mesh limit.

    Parameters
    ----------
    P : float
        Tip force (along +y; a negative value mirrors the solution).
    L, EI : float
        Length and bending stiffness.
    EA, GA : float, optional
        Axial and shear stiffness; ``inf`` (default) = inextensible /
        shear-rigid.
    n_out : int
        Number of equally spaced sample points of the returned shape.
    method : {"auto", "elliptic", "bvp"}
        ``"auto"`` uses the elliptic solution when ``EA = GA = inf`` and
        ``solve_bvp`` otherwise.  ``"bvp"`` forces the BVP route (also for
        infinite stiffnesses, for cross-checking).
    tol : float
        ``solve_bvp`` tolerance.

    Returns
    -------
    ElasticaSolution
    """
    P = float(P)
    L = float(L)
    EI = float(EI)
    if L <= 0 or EI <= 0 or EA <= 0 or GA <= 0:
        raise ValueError("L, EI, EA, GA must be positive")
    if method not in ("auto", "elliptic", "bvp"):
        raise ValueError(f"unknown method {method!r}")
    rigid = np.isinf(EA) and np.isinf(GA)
    if method == "elliptic" and not rigid:
        raise ValueError("the elliptic solution needs EA = GA = inf")
    if method == "auto":
        method = "elliptic" if rigid else "bvp"

    sign = 1.0 if P >= 0 else -1.0
    Pa = abs(P)
    s_out = np.linspace(0.0, L, int(n_out))

    if Pa == 0.0:
        def shape(s):
            s = np.asarray(s, dtype=float)
            return s.copy(), np.zeros_like(s), np.zeros_like(s)
    elif method == "elliptic":
        shape = _elastica_elliptic(Pa, L, EI)
    else:
        shape = _reissner_bvp(Pa, L, EI, float(EA), float(GA), tol)

    def signed_shape(s, _shape=shape):
        x, y, th = _shape(s)
        return x, sign * y, sign * th

    x, y, th = signed_shape(s_out)
    xt, yt, tt = signed_shape(np.array([L]))
    return ElasticaSolution(float(xt[0]), float(yt[0]), float(tt[0]),
                            s_out, x, y, th, signed_shape, method)


def _elastica_elliptic(P, L, EI):
    """Elliptic-integral elastica (P > 0); returns shape(s) -> (x, y, theta)."""
    lam = np.sqrt(P / EI)
    target = lam * L

    def params(theta_L):
        p = np.sin(np.pi / 4 + theta_L / 2)
        m = p * p
        phi0 = np.arcsin(min(1.0, 1.0 / (p * np.sqrt(2.0))))
        return p, m, phi0

    def residual(theta_L):
        p, m, phi0 = params(theta_L)
        # K(m) - F(phi0, m); ellipkm1 keeps accuracy as m -> 1.
        return special.ellipkm1(1.0 - m) - special.ellipkinc(phi0, m) - target

    hi = np.pi / 2
    # residual -> +inf as theta_L -> pi/2; step back until finite & positive
    eps = 1e-15
    while not np.isfinite(residual(hi - eps)):
        eps *= 10
    theta_L = optimize.brentq(residual, 0.0, hi - eps, xtol=1e-16,
                              rtol=4 * np.finfo(float).eps, maxiter=500)
    p, m, phi0 = params(theta_L)
    F0 = special.ellipkinc(phi0, m)
    E0 = special.ellipeinc(phi0, m)

    def shape(s):
        s = np.asarray(s, dtype=float)
        _, _, _, phi = special.ellipj(F0 + lam * s, m)
        x = 2.0 * p / lam * (np.cos(phi0) - np.cos(phi))
        y = s - 2.0 / lam * (special.ellipeinc(phi, m) - E0)
        th = 2.0 * np.arcsin(np.clip(p * np.sin(phi), -1.0, 1.0)) - np.pi / 2
        return x, y, th

    return shape


def _reissner_rhs_factory(alpha, eA, eG):
    """Non-dimensional Reissner ODE, state (theta, kappa, x, y) on t = s/L.

    alpha = P L^2 / EI, eA = P/EA, eG = P/GA.
    """

    def rhs(t, z):
        th, k = z[0], z[1]
        c, s = np.cos(th), np.sin(th)
        eps = eA * s
        gam = eG * c
        xp = (1.0 + eps) * c - gam * s
        yp = (1.0 + eps) * s + gam * c
        return np.array([k, -alpha * xp, xp, yp])

    return rhs


def _reissner_bvp(P, L, EI, EA, GA, tol):
    """solve_bvp for the Reissner cantilever (P > 0); returns shape(s)."""
    alpha = P * L * L / EI
    eA = 0.0 if np.isinf(EA) else P / EA
    eG = 0.0 if np.isinf(GA) else P / GA
    rhs = _reissner_rhs_factory(alpha, eA, eG)

    def bc(za, zb):
        return np.array([za[0], za[2], za[3], zb[1]])

    # Initial guess: the inextensible elastica (same branch).
    guess = _elastica_elliptic(P, L, EI)
    t0 = np.linspace(0.0, 1.0, 41)
    xg, yg, thg = guess(t0 * L)
    kg = alpha * (xg[-1] - xg) / L  # EI theta' = P (x_L - x)
    z0 = np.vstack([thg, kg, xg / L, yg / L])
    sol = integrate.solve_bvp(rhs, bc, t0, z0, tol=tol, bc_tol=1e-12,
                              max_nodes=100000)
    if not sol.success:
        raise RuntimeError(f"solve_bvp failed: {sol.message}")

    def shape(s):
        s = np.asarray(s, dtype=float)
        z = sol.sol(np.clip(s / L, 0.0, 1.0)).reshape(4, *s.shape)
        return z[2] * L, z[3] * L, z[0]

    return shape


# ---------------------------------------------------------------------------
# Pure bending
# ---------------------------------------------------------------------------


def cantilever_end_moment(M, L, EI, s=None):
    r"""Cantilever (clamped at s = 0 along +x) under an end moment M about +z.

    Curvature is constant, :math:`\kappa = M/EI`, so the beam bends into a
    circular arc of radius :math:`R = EI/M`:

    .. math::

        \theta(s) = \frac{M s}{EI},\qquad
        x(s) = R\sin\theta(s),\qquad y(s) = R\,(1-\cos\theta(s)).

    At :math:`M = 2\pi EI/L` the beam closes into a full circle
    (tip back at the origin, :math:`\theta_L = 2\pi`).  Evaluated in the
    form :math:`x = s\,\mathrm{sinc}`, :math:`y = s\,\theta/2\cdot
    \mathrm{sinc}^2(\theta/2)` so that M -> 0 is exact.

    Returns ``(x_tip, y_tip, theta_tip)``, or, if ``s`` is given, arrays
    ``(x(s), y(s), theta(s))``.
    """
    ss = np.asarray(L if s is None else s, dtype=float)
    th = M * ss / EI
    # np.sinc(z) = sin(pi z)/(pi z)
    x = ss * np.sinc(th / np.pi)
    y = ss * (th / 2.0) * np.sinc(th / (2.0 * np.pi)) ** 2
    if s is None:
        return float(x), float(y), float(th)
    return x, y, th


# ---------------------------------------------------------------------------
# Stability
# ---------------------------------------------------------------------------

_SUPPORTS = ("clamped-free", "pinned-pinned", "clamped-clamped",
             "clamped-pinned")


def euler_buckling_load(L, EI, support="clamped-free", mode=1):
    r"""Euler critical load of a straight column (shear-rigid, inextensible).

    .. math::

        P_{cr} = \frac{\pi^2 EI}{(K L)^2}

    ``support``:

    * ``"clamped-free"``   (K = 2):   :math:`\pi^2 EI/(4L^2)`
    * ``"pinned-pinned"``  (K = 1):   :math:`\pi^2 EI/L^2`
    * ``"clamped-clamped"`` (K = 1/2): :math:`4\pi^2 EI/L^2`
    * ``"clamped-pinned"``: :math:`(\beta L)^2 EI/L^2` with
      :math:`\tan\beta L = \beta L`, :math:`\beta L = 4.493409...`
      (K ~ 0.6992)

    ``mode`` > 1 gives higher eigenvalues: clamped-free
    :math:`((2n-1)\pi/2)^2`, pinned-pinned :math:`(n\pi)^2`,
    clamped-clamped (symmetric and antisymmetric modes merged)
    :math:`\{(2\pi)^2, 8.9868^2, (4\pi)^2, ...\}`, clamped-pinned the n-th
    root of :math:`\tan x = x`, all times :math:`EI/L^2`.
    """
    n = int(mode)
    if n < 1:
        raise ValueError("mode must be >= 1")
    if support == "clamped-free":
        c = ((2 * n - 1) * np.pi / 2.0) ** 2
    elif support == "pinned-pinned":
        c = (n * np.pi) ** 2
    elif support in ("clamped-pinned", "pinned-clamped"):
        c = _tan_x_eq_x_root(n) ** 2
    elif support == "clamped-clamped":
        # symmetric modes: beta L = 2 pi k; antisymmetric: tan(bL/2) = bL/2
        roots = sorted([2 * np.pi * k for k in range(1, n + 1)]
                       + [2.0 * _tan_x_eq_x_root(k) for k in range(1, n + 1)])
        c = roots[n - 1] ** 2
    else:
        raise ValueError(f"unknown support {support!r}; expected one of "
                         f"{_SUPPORTS}")
    return c * EI / L ** 2


def _tan_x_eq_x_root(n):
    """n-th positive root of tan(x) = x (4.4934..., 7.7253..., ...)."""
    f = lambda x: np.sin(x) - x * np.cos(x)
    a = n * np.pi + 1e-9
    b = n * np.pi + np.pi / 2 - 1e-9
    return optimize.brentq(f, a, b, xtol=1e-15, rtol=4 * np.finfo(float).eps)


# ---------------------------------------------------------------------------
# Linear (small deflection) solutions
# ---------------------------------------------------------------------------


def euler_bernoulli_cantilever(L, EI, a, P, x):
    r"""Linear Euler-Bernoulli cantilever (clamped at 0), point load P at s = a.

    Deflection v and slope v' at position x (0 <= x <= L, 0 < a <= L):

    .. math::

        v(x) = \begin{cases}
            \dfrac{P x^2 (3a - x)}{6EI}, & x \le a \\[1ex]
            \dfrac{P a^2 (3x - a)}{6EI}, & x \ge a
        \end{cases}
        \qquad
        v'(x) = \begin{cases}
            \dfrac{P x (2a - x)}{2EI}, & x \le a \\[1ex]
            \dfrac{P a^2}{2EI}, & x \ge a
        \end{cases}

    Tip load (a = L): :math:`v(L) = PL^3/(3EI)`, :math:`v'(L) = PL^2/(2EI)`.
    Returns ``(v, slope)`` (arrays if ``x`` is an array).
    """
    x = np.asarray(x, dtype=float)
    if not 0.0 < a <= L:
        raise ValueError("load position a must lie in (0, L]")
    if np.any((x < 0) | (x > L * (1 + 1e-12))):
        raise ValueError("x must lie in [0, L]")
    inner = x <= a
    v = np.where(inner, P * x ** 2 * (3 * a - x), P * a ** 2 * (3 * x - a)) / (6 * EI)
    th = np.where(inner, P * x * (2 * a - x), P * a ** 2) / (2 * EI)
    if v.ndim == 0:
        return float(v), float(th)
    return v, th


def timoshenko_cantilever(L, EI, GA, a, P, x):
    r"""Linear Timoshenko cantilever (clamped at 0), point load P at s = a.

    Euler-Bernoulli bending part plus the shear deflection (``GA`` includes
    the shear correction factor):

    .. math::

        v(x) = v_{EB}(x) + \frac{P\,\min(x, a)}{GA},\qquad
        \psi(x) = v_{EB}'(x)

    where :math:`\psi` is the cross-section rotation (the centreline slope is
    :math:`v' = \psi + P/GA` for x < a).  Tip load:
    :math:`v(L) = PL^3/(3EI) + PL/(GA)`, :math:`\psi(L) = PL^2/(2EI)`.
    Returns ``(v, psi)``.
    """
    v, psi = euler_bernoulli_cantilever(L, EI, a, P, x)
    v = v + P * np.minimum(np.asarray(x, dtype=float), a) / GA
    if np.ndim(v) == 0:
        return float(v), psi
    return v, psi


def axial_stiffness(EA, L):
    r"""Axial stiffness of a bar: :math:`k = EA/L` (tip displacement
    :math:`u = N L / EA`)."""
    return EA / L


def torsional_stiffness(GIp, L):
    r"""Torsional stiffness of a shaft: :math:`k = GI_p/L` (twist
    :math:`\varphi = T L / (G I_p)`)."""
    return GIp / L


def cantilever_natural_frequencies(L, EI, rhoA, n=5):
    r"""First ``n`` bending circular frequencies of a clamped-free
    Euler-Bernoulli beam (rad / time unit).

    .. math::

        \omega_k = (\beta_k L)^2 \sqrt{\frac{EI}{\rho A L^4}},\qquad
        \cos\beta L\,\cosh\beta L = -1

    :math:`\beta_k L = 1.8751041, 4.6940911, 7.8547574, ...`
    (:math:`\to (2k-1)\pi/2`).  The root is found from the well-conditioned
    form :math:`\cos x + 1/\cosh x = 0`.
    """
    f = lambda z: np.cos(z) + 1.0 / np.cosh(z)
    roots = []
    for k in range(1, int(n) + 1):
        c = (2 * k - 1) * np.pi / 2
        roots.append(optimize.brentq(f, c - 1.0, c + 1.0, xtol=1e-15,
                                     rtol=4 * np.finfo(float).eps))
    bl = np.array(roots)
    return bl ** 2 * np.sqrt(EI / (rhoA * L ** 4))

"""Mixed-integration-point (MIP) Newton: stresses at the integration points as Newton variables.

Magisano, Leonetti, Garcea, "How to improve efficiency and robustness of the Newton method in
geometrically nonlinear structural problems discretized via displacement-based finite
elements", CMAME 313 (2017).  The Hellinger-Reissner functional sampled at the integration
points, ``sum_g w_g [sigma_g . eps_g(u) - sigma_g . C^-1 sigma_g / 2]``, has the same
solutions as the displacement model.  Its Newton step with the stresses condensed out
point by point is

    (B^T C B + K_geo(sigma_k)) du = -R(u_k),
    sigma_k+1 = C (eps(u_k) + B(u_k) du - eps_0),

where R is the ordinary residual (stresses from the strains) and ``K_geo(sigma_k)`` the
geometric part of the tangent at the *extrapolated* stresses.  The only change from Newton is
that last point: a linear update of positions and tangents with finite rotations stretches a
stiff element by ~|dtheta|^2 / 2, and ordinary Newton puts the resulting spurious axial force
EA |dtheta|^2 / 2 into the next tangent, which then over-corrects (a zigzag; iteration counts:
docs/benchmarks.md, section 6); the extrapolated stresses do not contain it.  At
convergence ``sigma = C (eps - eps_0)`` to O(|du|^2): same solution, same quadratic rate.

``B(u_k) du`` is the directional derivative of the strains along the (limited) increment, taken
by central differences with a step of ``FD_STEP`` (um or rad) in the largest component, and
``eps(u_k)`` the mean of the two evaluations: truncation errors ~(FD_STEP)^2, round-off ~1e-16 /
FD_STEP relative to the strains.  It only affects the tangent (never the residual), so not the
converged state.

The extrapolation pays in the nonlinear phase of a solve (the first few updates of a thermal
step or a load step); later, in a few hard steps, and near limit points the mixed iteration
converges more slowly than ordinary Newton or cycles (a pull's snap-through: docs/benchmarks.md,
section 9).  So a solve is mixed for its
first ``ITERATIONS`` updates only and ordinary from that iterate on; and the callers watch the
residual (``watch``): after ``PATIENCE`` residuals without a new lowest (the start's not
counted) ``MixedStall`` is raised, and the caller redoes the solve, as after any failure, from
its start with ordinary Newton only.

Parts are objects with ``strains()``, ``stresses(strains)`` and ``evaluate(tangent, stresses)``
(``BeamModel`` for the HSR elements, ``Crosslinks``).
"""
import numpy as np

FD_STEP = 1e-5
PATIENCE = 4
# mixed updates per solve, then ordinary Newton from that iterate: the mixed iteration takes a
# thermal step through its nonlinear phase in ~3 updates where ordinary Newton zigzags for 6-8,
# but in a few hard steps it then converges more slowly or not at all (iteration counts by
# ITERATIONS: docs/benchmarks.md, section 6)
ITERATIONS = 4


class MixedStall(RuntimeError):
    """The mixed iteration made no progress for ``PATIENCE`` iterations (restart it ordinary)."""


class MixedStresses:
    """Extrapolated stresses of the parts of a model through one Newton solve.

    ``reset()`` at the start of a solve (the first tangent is the ordinary one);
    ``update(du)`` just before the increment ``du`` is applied; ``of(i)`` the stresses for part i
    (None: use the strains' own).
    """

    def __init__(self, model, parts, patience=PATIENCE, iterations=ITERATIONS):
        self.model = model
        self.parts = list(parts)
        self.patience = patience
        self.iterations = iterations  # mixed updates per solve (None: all); ordinary after them
        self.reset()

    def reset(self):
        self.values = None
        self._best, self._worse, self._seen, self._updates = np.inf, 0, 0, 0

    def watch(self, rn):
        """Record a residual norm of the solve; MixedStall after ``patience`` without a new lowest.

        The first (the start state's) is not counted: the first update of a thermal step or a load
        step overshoots it by 10-100x as a rule (ordinary Newton too)."""
        self._seen += 1
        if self._seen == 1:
            return
        if rn < self._best:
            self._best, self._worse = rn, 0
            return
        self._worse += 1
        if self._worse >= self.patience:
            raise MixedStall(f"no new lowest residual in {self._worse} mixed iterations (lowest {self._best:.3e})")

    def update(self, du):
        """sigma = C (eps(u) + d/dh eps(u + h du)|_0 - eps_0) for every part, at the current u."""
        m = self.model
        big = float(np.abs(du).max(initial=0.0))
        self._updates += 1
        if self.iterations is not None and self._updates > self.iterations:
            self.values = None
            return
        if big == 0.0 or not np.isfinite(big):
            self.values = None
            return
        h = FD_STEP / big
        base = m.state()
        m.apply_increment(h * du)
        ep = [p.strains() for p in self.parts]
        m.set_state(base)
        m.apply_increment(-h * du)
        em = [p.strains() for p in self.parts]
        m.set_state(base)
        # eps(u) = (eps(u + h du) + eps(u - h du)) / 2 + O(h^2): two strain evaluations, not three
        c0, c1 = 0.5, 0.5 / h
        self.values = [p.stresses(tuple(c0 * (b + c) + c1 * (b - c) for b, c in zip(sp, sm)))
                       for p, sp, sm in zip(self.parts, ep, em)]

    def of(self, i):
        return None if self.values is None else self.values[i]

"""The checks a stage's result must pass before its file is written as finished.

A result that fails one raises ``FinishCheckError`` (a ``ConvergenceError``: the CLI prints its one
line and exits 1); the finished file is not written, and the checkpoints written before stay (a
pull's ``pull_<experiment>.partial.h5`` keeps the levels that passed).

* **Finite state** (every stage): the node positions and tangents of the boundary nodes and every
  node quaternion are finite (the middle nodes' positions are NaN by design).
* **Equilibrium** (``equilibrate``, static method): the static residual's 2-norm is at most s tol,
  ``tol = numerics.equilibrate.tol``, s = ``NewtonSettings.stall_factor``: the widest the solver
  accepts (``tol``, or within s of it once the Newton increments are at round-off: stiff sections,
  e.g. linkers 100x stiffer, put the round-off floor of the residual above ``tol``; the file's
  ``converged`` attribute says whether ``tol`` itself was met).  The damped method is the paper's
  fixed-time protocol: its end state is generally not an equilibrium, and its file says so
  (``converged: false``).
* **Pull levels** (static pull; a dynamic pull's levels carry drag forces and are checked for
  finiteness only), at every recorded level k with force F_k along the unit vector v:

  - *residual*: ||R_free||_2 <= s tol_res F_k, the widest the Newton solver accepts (``tol_res F``,
    or within ``s = NewtonSettings.stall_factor`` of it once the increments are at round-off,
    ``beamfem/newton.py``);
  - *force balance*: |S_k + F_k v + H| <= sqrt(n) ||R_free||_2 + 1e-12 sqrt(n) (F_k + |H|), S_k the
    recorded sum of the reactions on the pinned shell (``reaction_sum``), H the constant residual
    sum over the held nodes (other clusters; zero with pruning), n the number of free DOFs,
    ||R_free|| the recorded residual of the level.  Every element's and crosslink's internal
    forces sum to zero over its position DOFs, so S_k + F_k v + H = -(sum of R over the free
    position DOFs), each component of which is at most sqrt(n) ||R_free||_2 (Cauchy-Schwarz).  The
    second term is the rounding of sums of n element forces of size F;
  - *work-energy*: the stored elastic energy (``elastic_energy``, from the equilibrated state)
    does not exceed the work of the dead load along the recorded path: with x_i = v . u_i the load
    point's displacement along the force (x_0 = 0, F_0 = 0), the trapezoid work
    W_k = sum_{i<=k} (F_i + F_{i-1}) (x_i - x_{i-1}) / 2 and its error bound for a force that is
    monotone in x on each interval, B_k = sum_{i<=k} (F_i - F_{i-1}) |x_i - x_{i-1}| / 2, the
    check is dE_k - W_k <= B_k + 1e-6 (|E_0| + |dE_k| + |W_k| + B_k).  It is one-sided: a
    snap-through past a limit point dissipates energy (the relaxation), which puts dE_k below the
    work; energy above the work of the load has no physical source.  The relative 1e-6 is far
    above the rounding of the energy sums and far below the bound's own slack on a smooth path
    (about B_k, percents).
"""
import numpy as np

from beamfem.newton import NewtonSettings
from beamfem.static import ConvergenceError


class FinishCheckError(ConvergenceError):
    """A result failed a finish check: it is not written as finished."""


FORCE_ROUNDING = 1e-12  # relative rounding of a sum of element forces (per sqrt of the DOF count)
ENERGY_RTOL = 1e-6
STALL_FACTOR = NewtonSettings().stall_factor  # the solver's residual acceptance at round-off


def _fail(label, check, detail, kept):
    raise FinishCheckError(f"{label}finish check '{check}' failed: {detail}; not written as finished{kept}")


def finite_state(model, label=""):
    """FinishCheckError if a boundary node's position or tangent or any quaternion is not finite."""
    b = model.node_boundary
    for name, a in (("node_position", model.node_r[b]), ("node_tangent", model.node_t[b]),
                    ("node_quaternion", model.node_q)):
        bad = ~np.isfinite(a).all(axis=-1)
        if bad.any():
            _fail(label, "finite state", f"{int(bad.sum())} {name} value(s) not finite (first at row "
                                         f"{int(np.argmax(bad))})", "")


def equilibrated(model, attrs, label=""):
    """The finite state, and ``residual_norm <= STALL_FACTOR tolerance`` for the static method
    (``attrs``: the ``equilibrated.h5`` attributes)."""
    finite_state(model, label)
    rn, tol = float(attrs["residual_norm"]), float(attrs["tolerance"])
    if attrs["method"] == "static" and not rn <= STALL_FACTOR * tol:
        _fail(label, "equilibrium", f"static residual {rn:.3e} > {STALL_FACTOR:g} tol = {STALL_FACTOR * tol:.3e} "
                                    f"(numerics.equilibrate.tol = {tol:g}; the solver's widest acceptance)", "")


class PullChecks:
    """The pull-level checks of a pull on ``setup`` with its ``mech``, force direction ``v`` (3,).

    Built at the equilibrated state (the held nodes' residual sum H is taken there: held DOFs do
    not move); ``kept``: the name of the partial checkpoint that holds the levels before a failed
    one.  Call with the recorder's rows (name -> list, one entry per level)."""

    def __init__(self, setup, mech, v, label="", kept=None):
        m = setup.model
        self.v, self.label, self.kept = np.asarray(v, float), label, kept
        self.static = setup.p["mode"] == "static"
        self.tol_res = float(setup.p["tol_res"])
        self.n_free = int(np.count_nonzero(mech.free))
        b = np.nonzero(m.node_boundary)[0]
        r_dofs = m.node_dof[b][:, None] + np.arange(3)
        held = mech.fixed[r_dofs].all(axis=1) & ~np.isin(r_dofs[:, 0], setup.pinned_r)
        saved = mech.external
        mech.external = np.zeros(m.ndof)
        self.held_sum = mech.static_residual()[r_dofs[held]].sum(axis=0)
        mech.external = saved
        self.e0 = float(mech.elastic_energy())

    def __call__(self, rows):
        F = np.asarray(rows["force_pN"], float)
        k = len(F)
        for name in ("load_point_displacement", "reaction_sum", "elastic_energy", "residual_norm",
                     "node_displacement", "element_axial_force", "element_energy", "crosslink_force"):
            for i, a in enumerate(rows[name]):
                if not np.isfinite(np.nan_to_num(np.asarray(a, float), nan=0.0) if name == "node_displacement"
                                   else np.asarray(a, float)).all():
                    self._fail(i, F, "finite values", f"'{name}' holds a non-finite value")
        if not self.static or not k:
            return
        rn = np.asarray(rows["residual_norm"], float)
        self._residuals(F, rn)
        self._balance(F, np.asarray(rows["reaction_sum"], float), rn)
        x = np.asarray(rows["load_point_displacement"], float) @ self.v
        self._work(F, x, np.asarray(rows["elastic_energy"], float))

    def _fail(self, i, F, check, detail):
        kept = f"; the {i} level(s) before are kept in {self.kept}" if self.kept and i else ""
        _fail(self.label, check, f"level {i + 1} ({F[i]:g} pN): {detail}", kept)

    def _residuals(self, F, rn):
        for i in range(len(F)):
            tol = STALL_FACTOR * self.tol_res * F[i]
            if not rn[i] <= tol:
                self._fail(i, F, "residual", f"static residual {rn[i]:.3e} pN > {STALL_FACTOR:g} tol_res F = "
                                             f"{tol:.3e} pN (the solver's widest acceptance)")

    def _balance(self, F, reaction, rn):
        root_n = np.sqrt(self.n_free)
        hn = float(np.linalg.norm(self.held_sum))
        for i in range(len(F)):
            err = float(np.linalg.norm(reaction[i] + F[i] * self.v + self.held_sum))
            tol = root_n * rn[i] + FORCE_ROUNDING * root_n * (F[i] + hn)
            if not err <= tol:
                self._fail(i, F, "force balance", f"|sum of reactions + F v| = {err:.3e} pN > tolerance {tol:.3e} pN "
                                                  f"(sqrt(n = {self.n_free} free DOFs) x residual {rn[i]:.3e} pN + rounding)")

    def _work(self, F, x, dE):
        F0 = np.concatenate([[0.0], F[:-1]])
        dx = np.diff(np.concatenate([[0.0], x]))
        W = np.cumsum(0.5 * (F + F0) * dx)
        B = np.cumsum(0.5 * (F - F0) * np.abs(dx))
        for i in range(len(F)):
            slack = B[i] + ENERGY_RTOL * (abs(self.e0) + abs(dE[i]) + abs(W[i]) + B[i])
            if not dE[i] - W[i] <= slack:
                self._fail(i, F, "work-energy", f"stored energy {dE[i]:.6g} aJ exceeds the work of the load "
                                                f"{W[i]:.6g} aJ (trapezoid) by {dE[i] - W[i]:.3e} aJ > bound "
                                                f"{slack:.3e} aJ")

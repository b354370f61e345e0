"""Stage 3, ``netforce pull``: a point force of fixed direction on the equilibrated network.

The paper's protocol (:289-304), config section ``pull``, its solver tuning under
``numerics.pull`` (every key in ``docs/config.md``)::

    pull: {directions: [+t, -t, +n1, -n1, +n2, -n2], levels: null, filament: null, s: null,
           shell: 0.5, shell_frame: wrapped, pin: positions, mode: static, ramp_time: 1.0, dt: 0.01,
           prerefine: 0, refine_near: []}
    numerics:
      pull: {tol_res: 1.0e-10, max_iter: 25, max_cuts: 12, relax_steps: 2000, regularization_time: 1.0e4,
             prune: true, refine_rounds: 3, refine_psi: 1.0, relax_after_cuts: 1, newton: mixed,
             reuse_factors: true, redo_ordinary: first, relax_step_max_iter: 8, relax_step_rtol: 0.1}

* **Periodicity removed.**  Positions are stored unwrapped, so every filament is a continuous curve;
  during the pull nothing is wrapped or re-imaged any more and the box does not deform.  The
  connections that cross a face (elements of a filament that crosses it, crosslinks with a periodic
  shift) are kept as they are: each of them passes through the pinned shell.
* **Pinned shell.**  Every filament boundary node whose position, *wrapped into the box*
  (``shell_frame: wrapped``), lies within ``shell`` (0.5 um) of a box face gets zero displacement.
  The wrapped frame is the paper's: 4C keeps nodal positions in the box and measures the shell
  there (model.md section 5), so the shell is exactly the slab between the brown and the black box of
  the paper's figure 1C.  (``unwrapped`` pins nodes outside the inner box [shell, L - shell]^3 in
  the stored coordinates, which also holds every filament piece that pokes out of the box.)
  ``pin: positions`` (default) fixes the three position DOFs only ("zero displacement"); tangents
  and rotations stay free.  ``pin: all`` also fixes the rotation and tangent DOFs of those nodes.
* **Load point.**  Filament ``filament`` at reference arc length ``s`` (um, or ``start``/``mid``/
  ``end``); default: the midpoint of the filament whose midpoint (equilibrated, minimum image) is
  nearest the box centre.  The elongated scene uses ``filament: 0, s: end`` (the central filament
  is filament 0) with direction ``+t`` (outward at ``s = L``: tensile).
* **Directions** (fixed in space, dead load): ``+t``/``-t`` along the unit tangent r'/|r'| at the
  load point in the equilibrated state; ``+n1``/``-n1``, ``+n2``/``-n2`` along the normals
  ``n1 = normalize(e_k x t)`` (e_k the global axis least parallel to t) and ``n2 = t x n1``.
* **Experiments at other load points**: an entry ``DIR@AT`` of ``directions`` (AT = ``start``,
  ``mid``, ``end`` or an arc length in um) pulls along DIR at arc length AT of the same filament
  instead of ``s``; its output is ``pull_DIR@AT.h5``.  The elongated scene's ``[+t, -t@start]``
  are the two tensile pulls, one at each end of the central filament (20 pulls from 10 networks,
  as the paper).
* **Levels**: the force magnitude at which results are recorded, pN (default 0.5, 1, 2, ..., 10,
  15, 20, 30, ..., 100).  ``mode: static`` (default): load continuation through the levels, each
  level a regularized Newton solve (iteration matrix ``K + C/regularization_time``, exact static
  residual; ``pipelines/mechanics.py``) from the previous level, the increment halved on failure
  (``relax_after_cuts`` = 1 time, at most ``max_cuts``), then a pseudo-time relaxation (past a
  limit point smaller load steps cannot help; its steps solved to ``relax_step_rtol`` = 0.1 of the
  static residual at their start, folded iterates ending it for the refinement round); converged
  when the static residual's 2-norm is below ``tol_res * F``.  ``mode: dynamic``: the paper's ramp, the force rising
  linearly to the last level over ``ramp_time`` with the filament drag (implicit Euler, step ``dt``
  and the level times).
* **Disconnected parts.**  Only filaments connected to the loaded filament through crosslinks are
  solved; all DOFs of the others are held (their state is carried over unchanged; they carry no
  load).  The loaded cluster must contain at least one pinned node.
* **Load-free parts** (``prune: true``, static mode only).  Parts of the loaded cluster hanging on a
  single connection (a node or a crosslink) that leads neither to the load nor to the shell --
  dangling filament ends beyond their last crosslink, filaments hanging on one crosslink -- carry
  no force or moment; they are left out of the solve and moved rigidly with their attachment before
  every recorded level (exact for a static equilibrium; ``pipelines/load_path.py``).  The viscous
  ramp keeps them: their drag loads the network.

* **Uniform refinement** (``prerefine``: n).  Every element of every filament is halved n times
  (``pipelines/network/refine.py``) and the network re-equilibrated at zero force before the
  pulls: the assembled network is the same, its filaments are discretized finer for the pull.
* **Refinement near the load** (``refine_near``: radii r_1, r_2, ... in um).  A filament with a
  boundary node within r_k of the load point (equilibrated state, minimum image) has its elements
  halved once for every such radius (``pipelines/network/refine.py: levels_near``); the others keep
  the equilibrated discretization.  The refined network is re-equilibrated at zero force once
  (``nearest_equilibrium``), kept in ``RUN/refined_near.h5`` and loaded by the network's other
  pulls (``cached_local_setup``).  The load deforms a region around its point: elements are fine
  where the filaments bend and coarse (the assembly's) in the far field, which carries little
  force (accuracy and run time against uniform refinement: ``docs/benchmarks.md``).
* **Adaptive refinement** (``refine_rounds``, ``refine_psi``).  A level that cannot be converged
  because a filament folds more tightly than its elements can represent (the triad interpolation
  of an element needs less than pi of rotation between its middle and end nodes) triggers a
  rerun on a network whose offending filaments (|Psi| > ``refine_psi`` rad at the last converged
  level) have their elements halved; the levels already reached are re-solved from their coarse
  solutions mapped onto the new elements (a few Newton iterations each); see ``run_adaptive``.

Output ``pull_<direction>.h5``: layout in ``docs/hdf5.md``.
"""
import os
import sys
import time as _time
from pathlib import Path

import numpy as np

from beamfem import post
from beamfem.elements import _hsr_kernels as hk
from beamfem.loads import PointLoad, external_forces
from beamfem.model import triad_from_tangent
from beamfem.newton import NewtonFailure
from beamfem.static import ConvergenceError  # the CLI maps it to exit code 1
from pipelines import checkpoint, finish_checks, pull_record
from pipelines.assemble import Progress
from pipelines.config import ConfigError
from pipelines.equilibrate import OUTPUT as EQUILIBRATED, load_network, nearest_equilibrium, refined_equilibrium
from pipelines.load_path import carry, load_path
from pipelines.network.refine import element_rotation_angles, levels_near, refined_levels, refined_state
from pipelines.network import components
from pipelines.mechanics import Mechanics
from pipelines.scene import experiment


class PullError(ConvergenceError):
    """A load level could not be converged."""


def output_name(direction):
    return f"pull_{direction}.h5"


# --- set-up -------------------------------------------------------------------------------------

def filament_components(net):
    """Component label (nf,) of every filament in the filament-crosslink graph (its smallest index)."""
    return components.filament_components(len(net.model.filaments), net.crosslink_topology()["filament"])


def filament_nodes(model, f):
    return np.unique(model.elements.nodes[model.filaments[f].elements].ravel())


def centre_positions(model):
    """Element-centre (xi = 0) positions (ne, 3), unwrapped: r = (r1 + r2)/2 + l/8 (t1 - t2)."""
    n = model.elements.nodes
    l = model.elements.l[:, None]
    r, t = model.node_r, model.node_t
    return 0.5 * (r[n[:, 0]] + r[n[:, 1]]) + l / 8.0 * (t[n[:, 0]] - t[n[:, 1]])


def choose_load_point(net, p):
    """(filament, s) of the load point from the ``pull`` section (``p["s"]``: None, start, mid,
    end or um)."""
    m = net.model
    box = net.scene.box
    fil = p["filament"]
    if fil is None:
        centre = 0.5 * box
        best, dmin = -1, np.inf
        for i, f in enumerate(m.filaments):
            e, xi = m.locate(i, 0.5 * f.length)
            d = post.point_values(m, e, xi)["position"] - centre
            d -= box * np.round(d / box)
            if np.linalg.norm(d) < dmin:
                best, dmin = i, float(np.linalg.norm(d))
        fil = best
    if not 0 <= fil < len(m.filaments):
        raise ConfigError(f"key 'pull.filament': filament {fil} does not exist (network has {len(m.filaments)})")
    L = m.filaments[fil].length
    s = p["s"]
    s = {None: 0.5 * L, "mid": 0.5 * L, "start": 0.0, "end": L}.get(s, s) if isinstance(s, str) or s is None else float(s)
    if not 0.0 <= s <= L * (1 + 1e-12):
        raise ConfigError(f"key 'pull.s': {s} um is outside filament {fil} (length {L:g} um)")
    return int(fil), float(min(s, L))


def shell_nodes(net, p):
    """Boundary node ids in the pinned shell."""
    m = net.model
    box = net.scene.box
    d = p["shell"]
    b = np.nonzero(m.node_boundary)[0]
    r = m.node_r[b]
    if p["shell_frame"] == "wrapped":
        r = r - box * np.floor(r / box)
    inside = np.all((r >= d) & (r <= box - d), axis=1)
    return b[~inside]


def frame(t):
    """Unit tangent and the two normals of the documented convention."""
    g = triad_from_tangent(t)
    return g[:, 0], g[:, 1], g[:, 2]


def direction_vector(direction, t):
    t, n1, n2 = frame(t)
    sign = 1.0 if direction[0] == "+" else -1.0
    return sign * {"t": t, "n1": n1, "n2": n2}[direction[1:]]


class PullSetup:
    """Everything a pull needs, built once per equilibrated network and load point: pins, cluster,
    load point.  ``at``: the load point's arc length of an experiment ``DIR@AT`` (overrides
    ``pull.s``; None: ``pull.s``)."""

    def __init__(self, net, solver=None, at=None):
        self.net = net
        p = self.p = net.scene.pull
        m = self.model = net.model
        self.at = at
        self.filament, self.s = choose_load_point(net, p if at is None else {**p, "s": at})
        self.element, self.xi = m.locate(self.filament, self.s)
        pv = post.point_values(m, self.element, self.xi)
        self.load_point0 = pv["position"].copy()
        self.tangent = pv["tangent"].copy()
        comp = filament_components(net)
        self.in_cluster = comp == comp[self.filament]
        cluster_nodes = np.unique(np.concatenate([filament_nodes(m, f) for f in np.nonzero(self.in_cluster)[0]]))
        held = np.ones(len(m.node_q), bool)
        held[cluster_nodes] = False
        shell = shell_nodes(net, p)
        self.pinned = np.intersect1d(shell, cluster_nodes)
        if len(self.pinned) == 0:
            raise ConfigError(f"the loaded filament {self.filament} belongs to a cluster of "
                              f"{int(self.in_cluster.sum())} filaments none of whose nodes lies in the pinned "
                              f"shell (pull.shell = {p['shell']} um): no static equilibrium under a point force")
        fixed = np.zeros(m.ndof, bool)
        for n in np.nonzero(held)[0]:
            for fld in (("r", "theta", "t") if m.node_boundary[n] else ("theta",)):
                fixed[m.node_field_dofs(n, fld)] = True
        self.pinned_r = np.concatenate([m.node_field_dofs(n, "r") for n in self.pinned])
        fields = ("r",) if p["pin"] == "positions" else ("r", "theta", "t")
        for n in self.pinned:
            for fld in fields:
                fixed[m.node_field_dofs(n, fld)] = True
        load_nodes = m.elements.nodes[self.element, :2]
        pinned = set(self.pinned.tolist())
        if all(n in pinned for n in load_nodes):
            raise ConfigError(f"the load point (filament {self.filament}, s = {self.s:g} um) lies on an element "
                              f"whose nodes are all pinned (pull.shell = {p['shell']} um)")
        on_node = {-1.0: load_nodes[0], 1.0: load_nodes[1]}.get(float(np.round(self.xi, 12)))
        if on_node is not None and on_node in pinned:
            raise ConfigError(f"the load point (filament {self.filament}, s = {self.s:g} um) is node {on_node}, "
                              f"which is pinned (pull.shell = {p['shell']} um): it could not move")
        self.path = None
        self.last_worst_rotation = np.zeros(0)  # of the last run_pull's Newton iterates (ne,), rad
        if p["mode"] == "static" and p["prune"]:
            cluster_elements = np.concatenate([m.filaments[f].elements for f in np.nonzero(self.in_cluster)[0]])
            self.path = load_path(m, net.crosslinks, cluster_elements, self.element, self.pinned)
            for n in self.path.held_nodes:
                for fld in (("r", "theta", "t") if m.node_boundary[n] else ("theta",)):
                    fixed[m.node_field_dofs(n, fld)] = True
        self.fixed = fixed
        self.solver = solver
        self.reference_state = m.state()

    def constrained(self, state):
        """``state`` with every held or pinned field (position r, rotation, tangent t of a node)
        reset to the equilibrated one: a guess from elsewhere must keep the Dirichlet values."""
        m, fixed = self.model, self.fixed
        b, d = m.node_boundary, m.node_dof

        def held(off):  # (nn,) all three DOFs at node_dof + off fixed (clipped: masked below)
            return fixed[np.minimum(d[:, None] + off + np.arange(3), m.ndof - 1)].all(axis=1)

        masks = (b & held(0), b & held(6), np.where(b, held(3), held(0)))  # r, t, q
        out = tuple(a.copy() for a in state)
        for a, ref, mask in zip(out, self.reference_state, masks):
            a[mask] = ref[mask]
        return out

    def mechanics(self):
        """The ``Mechanics`` of a pull: the load-free parts (if pruned) left out of the solve."""
        kept = (None, None) if self.path is None else (self.path.element_kept, self.path.link_kept)
        # the assembly's solver settings: float32 factors refined in double, factors reused by
        # converging iterates, the increment test by an estimate with the last factors (measured:
        # benchmarks/bench_pull_settings.py, docs/benchmarks.md)
        return Mechanics(self.net, self.fixed, solver=self.solver, element_kept=kept[0], link_kept=kept[1],
                         mixed=self.p["newton"] == "mixed", reuse_factors=self.p["reuse_factors"],
                         single=True, estimate_increment=True)

    def carry(self):
        """Move the load-free parts rigidly with their attachments (a no-op without pruning)."""
        if self.path is not None:
            carry(self.model, self.net.crosslinks, self.path, self.reference_state)

    def unit_force_vector(self, direction):
        v = direction_vector(direction, self.tangent)
        f, _ = external_forces(self.model, [PointLoad(self.element, self.xi, v, np.zeros(3))], 1.0)
        return v, f


# --- recording ----------------------------------------------------------------------------------

def _rotmats(q):
    """Rotation matrices (n, 3, 3) of unit quaternions (n, 4) = (w, x, y, z)."""
    w, x, y, z = q.T
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                     np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                     np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], 1)


def element_axial_forces(model):
    """Axial force N = EA (Gamma_1 - Gamma_0,1) at every element centre (xi = 0), pN, vectorized.

    At xi = 0 the Hermite derivative is dr/dxi = 3/4 (r2 - r1) - l/8 (t1 + t2), the interpolated
    triad is the middle node's (Psi(0) = 0) and Gamma_0 is the reference strain stored at the middle
    force (Lobatto) point; equals ``beamfem.post.element_centre_axial_force`` (tested).
    """
    el = model.elements
    n, l = el.nodes, el.l[:, None]
    r, t = model.node_r, model.node_t
    drdxi = 0.75 * (r[n[:, 1]] - r[n[:, 0]]) - l / 8.0 * (t[n[:, 0]] + t[n[:, 1]])
    rp = drdxi / el.jf[:, 1:2]
    g1 = _rotmats(model.node_q[n[:, 2]])[:, :, 0]
    return el.cf[:, 0] * (np.einsum("ij,ij->i", g1, rp) - el.g0[:, 1, 0])


class Recorder:
    def __init__(self, setup, mech):
        self.setup, self.mech = setup, mech
        m = setup.model
        self.r0 = m.node_r.copy()
        self.E0 = mech.elastic_energy()
        self.rows = {k: [] for k in ("force_pN", "load_point_displacement", "iterations", "iterations_attempted",
                                     "reaction_sum",
                                     "elastic_energy", "residual_norm", "node_displacement",
                                     "element_axial_force", "element_energy", "crosslink_force", "wall_time_s")}
        self.reference = {
            "element_axial_force": (element_axial_forces(m), "pN", "axial force N at element centres"),
            "element_energy": (m.element_energies(), "aJ", "axial, shear, torsion, bending"),
            "element_centre": (centre_positions(m), "um", "unwrapped"),
            "node_position": (self.r0.copy(), "um", "unwrapped; NaN on middle nodes"),
            "load_point": (setup.load_point0, "um", "unwrapped"),
            "crosslink_force": (self._link_forces(), "pN", "material N, Q2, Q3"),
            "elastic_energy": (self.E0, "aJ", "filaments + crosslinks, equilibrated state"),
        }
        self.t0 = _time.perf_counter()
        self.states = []  # model state at every recorded level (warm starts after a refinement)
        self.attempted = mech.counters.get("iterations", 0)
        self.checkpoint = None  # called with the recorder after every level (pull_record.LevelCheckpoint)
        self.check = None  # finish_checks.PullChecks: a level that fails them is not checkpointed

    def _link_forces(self):
        links = self.mech.links
        return links.forces()[1] if links.n else np.zeros((0, 3))

    def record(self, F, iterations):
        s, m, mech = self.setup, self.setup.model, self.mech
        s.carry()
        R = mech.static_residual()
        pos = post.point_values(m, s.element, s.xi)["position"]
        row = self.rows
        row["force_pN"].append(F)
        row["load_point_displacement"].append(pos - s.load_point0)
        row["iterations"].append(iterations)
        done = mech.counters.get("iterations", 0)
        row["iterations_attempted"].append(done - self.attempted)
        self.attempted = done
        row["reaction_sum"].append(R[s.pinned_r].reshape(-1, 3).sum(axis=0))
        ee = m.element_energies()  # once per level: the energy sum and the per-element record
        le, lf = mech.links.forces() if mech.links.n else (np.zeros(0), np.zeros((0, 3)))
        row["elastic_energy"].append(float(ee.sum() + (le.sum() if mech.links.n else 0.0)) - self.E0)
        row["residual_norm"].append(float(np.linalg.norm(R[mech.free])))
        row["node_displacement"].append(m.node_r - self.r0)
        row["element_axial_force"].append(element_axial_forces(m))
        row["element_energy"].append(ee)
        row["crosslink_force"].append(lf)
        row["wall_time_s"].append(_time.perf_counter() - self.t0)
        self.states.append(m.state())
        if self.check is not None:
            self.check(self.rows)
        if self.checkpoint is not None:
            self.checkpoint(self)

    def groups(self):
        r = {k: np.array(v) for k, v in self.rows.items()}
        ncl = self.mech.links.n
        if ncl == 0:
            r["crosslink_force"] = np.zeros((len(r["force_pN"]), 0, 3))
        levels = {
            "force_pN": (r["force_pN"], "pN", "force magnitude at the recorded levels"),
            "load_point_displacement": (r["load_point_displacement"], "um", "from the equilibrated state"),
            "iterations": (r["iterations"], "1", "Newton iterations since the previous level"),
            "iterations_attempted": (r["iterations_attempted"], "1",
                                     "Newton iterations since the previous level, failed solves included"),
            "reaction_sum": (r["reaction_sum"], "pN", "sum of the reaction forces on the pinned shell"),
            "elastic_energy": (r["elastic_energy"], "aJ", "total elastic energy minus the equilibrated one"),
            "residual_norm": (r["residual_norm"], "pN", "2-norm of the static residual at the free DOFs"),
            "node_displacement": (r["node_displacement"], "um", "from the equilibrated state; NaN on middle nodes"),
            "element_axial_force": (r["element_axial_force"], "pN", "axial force N at element centres"),
            "element_energy": (r["element_energy"], "aJ", "axial, shear, torsion, bending per element"),
            "crosslink_force": (r["crosslink_force"], "pN", "material N, Q2, Q3 of every crosslink"),
            "wall_time_s": (r["wall_time_s"], "s", "wall time when the level was reached"),
        }
        s = self.setup
        pull = {"pinned_nodes": (s.pinned, "1", "node ids in the pinned shell (of the loaded cluster)"),
                "cluster_filaments": (np.nonzero(s.in_cluster)[0], "1", "filaments solved (connected to the loaded one)")}
        return {"levels": levels, "reference": self.reference, "pull": pull}


# --- the solves ---------------------------------------------------------------------------------

FOLD_LIMIT = 2.8  # rad: an iterate this close to the pi limit of the triad interpolation
FOLD_CUTS = 3  # step cuts at a level before folded iterates send the pull to refinement


def _static_levels(setup, mech, f_unit, rec, bar, label="", warm=(), start=0):
    """Load continuation through the recorded levels from level ``start`` (the model at level
    ``start - 1``'s equilibrium); ``warm[k]``: a guess of level k's state."""
    mech.watch_rotations = True
    levels = setup.p["levels"]
    F_prev = levels[start - 1] if start else 0.0
    for k, F in enumerate(levels[start:], start):
        mech.worst_rotation = np.zeros(0)  # per level: the failing level's iterates decide
        iters = _reach_level(setup, mech, f_unit, F_prev, F, label, warm[k] if k < len(warm) else None)
        F_prev = F
        rec.record(F, iters)
        bar.update(k + 1, 0, F=f"{F:g}pN", newton=iters)


def _warm_level(setup, mech, f_unit, F, guess):
    """Newton iterations of a solve at force F started from ``guess``, or None if it fails."""
    p, saved, worst = setup.p, setup.model.state(), mech.worst_rotation
    setup.model.set_state(setup.constrained(guess))
    mech.external = F * f_unit
    try:
        return mech.newton_static(p["regularization_time"], F, p["tol_res"], p["max_iter"])
    except NewtonFailure:  # the guess was on another branch: as if it had not been tried
        setup.model.set_state(saved)
        mech.worst_rotation = worst
        return None


def _fold_check(mech):
    """A relaxation callback ending it (NewtonFailure) once an iterate folds an element beyond
    ``FOLD_LIMIT``: loosely solved steps would otherwise relax on through folds that the elements
    cannot represent, where the refinement round is the way out."""
    def check(step, dt, rn):
        if mech.worst_rotation.max(initial=0.0) > FOLD_LIMIT:
            raise NewtonFailure(f"relaxation step {step}: an element folds to |Psi| = "
                                f"{mech.worst_rotation.max():.3f} rad")
    return check


def _reach_level(setup, mech, f_unit, F_prev, F, label, guess=None):
    """Continue from the equilibrium at F_prev to F (pN); Newton iterations used.

    ``guess``: a state near an equilibrium at F (a coarser discretization's), tried once when the
    first continuation step fails: continuation comes first because it follows the path (the
    guess may lie on another branch), the guess then saves the cuts and the relaxation of a limit
    point that the coarse pull has already passed."""
    p = setup.p
    tol, h = p["tol_res"], p["regularization_time"]
    cur, sub, iters, cuts = F_prev, F - F_prev, 0, 0
    # a level that still fails after a few halvings is usually past a limit point (snap-through),
    # where smaller load steps cannot help but the pseudo-time relaxation can
    min_sub = (F - F_prev) / 2 ** min(p["max_cuts"], p["relax_after_cuts"])
    while cur < F * (1 - 1e-14):
        trial = min(cur + sub, F) if cur + 1.5 * sub < F else F
        mech.external = trial * f_unit
        saved = setup.model.state()
        try:
            redo = p["redo_ordinary"] == "always" or (p["redo_ordinary"] == "first" and cuts == 0)
            iters += mech.newton_static(h, trial, tol, p["max_iter"], redo_ordinary=redo)
        except NewtonFailure as err:
            setup.model.set_state(saved)
            if guess is not None:
                got = _warm_level(setup, mech, f_unit, F, guess)
                guess = None
                if got is not None:
                    return iters + got
                mech.external = trial * f_unit
            cuts += 1
            folded = mech.worst_rotation.max(initial=0.0) > FOLD_LIMIT
            if sub > min_sub and not (folded and cuts >= FOLD_CUTS):
                sub *= 0.5
                continue
            if folded:  # neither smaller steps nor relaxation can help: refine
                raise PullError(f"{label}force level {F:g} pN: no equilibrium at {trial:.6g} pN: Newton "
                                f"iterates fold an element to |Psi| = {mech.worst_rotation.max():.3f} rad "
                                f"(limit pi) ({err})") from None
            try:
                iters += mech.relax(trial, tol, dt0=p["dt"], h_newton=h, max_iter=p["max_iter"],
                                    max_steps=p["relax_steps"], step_max_iter=p["relax_step_max_iter"],
                                    step_rtol=p["relax_step_rtol"],
                                    on_step=None if p["relax_step_rtol"] is None else _fold_check(mech))["iterations"]
            except NewtonFailure as err2:
                raise PullError(f"{label}force level {F:g} pN: no equilibrium at {trial:.6g} pN "
                                f"(Newton: {err}; relaxation: {err2})") from None
        cur = trial
        sub = min(2 * sub, F - F_prev)
    return iters


def _dynamic_levels(setup, mech, f_unit, rec, bar, label="", start=0):
    """The viscous ramp, from level ``start`` (the model in level ``start - 1``'s state)."""
    p = setup.p
    levels = np.array(p["levels"])
    T, Fmax = p["ramp_time"], levels[-1]
    t_levels = levels / Fmax * T
    grid = np.union1d(np.arange(1, int(np.ceil(T / p["dt"] - 1e-9)) + 1) * p["dt"], t_levels)
    grid = grid[grid <= T * (1 + 1e-12)]
    t, k, iters = 0.0, start, 0
    if start:  # the first grid time at which level start - 1 was recorded
        t = float(grid[np.nonzero(np.abs(t_levels[start - 1] - grid) <= 1e-12 * T)[0][0]])
        grid = grid[grid > t]
    for t_next in grid:
        done, h, level = t, t_next - t, 0
        while done < t_next - 1e-15:
            step = min(h, t_next - done)
            Fs = Fmax * (done + step) / T
            mech.external = Fs * f_unit
            saved = setup.model.state()
            try:
                iters += mech.step(step, max(Fs, 0.5), max(p["tol_res"], 1e-9), p["max_iter"])
            except NewtonFailure as err:
                setup.model.set_state(saved)
                level += 1
                if level > p["max_cuts"]:
                    raise PullError(f"{label}dynamic ramp: step at t = {done:.6g} s failed after {p['max_cuts']} halvings: {err}") from None
                h *= 0.5
                continue
            done += step
        t = t_next
        while k < len(levels) and abs(t_levels[k] - t) <= 1e-12 * T:
            rec.record(float(levels[k]), iters)
            bar.update(k + 1, 0, F=f"{levels[k]:g}pN", newton=iters)
            iters = 0
            k += 1


def run_pull(setup, direction, out_path, realization=0, progress=True, refinement=None, warm=(), resume=None,
             checkpoint=None):
    """One pull experiment from the equilibrated state held by ``setup``; writes ``out_path``.

    ``warm``: states (``BeamModel.state()``) near the equilibria of the first levels (a refinement
    rerun's mapped solutions), tried where direct continuation fails.  A ``PullError`` carries the
    states of the levels that were reached (``err.states``).  ``resume``: a
    ``pull_record.ResumePoint`` to continue from; ``checkpoint``: called after every level
    (``pull_record.LevelCheckpoint``).
    """
    token = direction
    direction, at = experiment(token)
    if at != setup.at:
        raise ValueError(f"experiment {token!r} run on a set-up for load point {setup.at!r}")
    net, m, p = setup.net, setup.model, setup.p
    m.set_state(setup.reference_state)
    mech = setup.mechanics()
    v, f_unit = setup.unit_force_vector(direction)
    rec = Recorder(setup, mech)
    label = f"{Path(out_path).parent.name}/{Path(out_path).name}: "
    rec.check = finish_checks.PullChecks(setup, mech, v, label, None if checkpoint is None else checkpoint.path.name)
    start = pull_record.restore(rec, resume) if resume is not None else 0
    rec.checkpoint = checkpoint
    bar = Progress(len(p["levels"]), f"pull {token}", progress)
    t0, c0 = _time.perf_counter(), _time.process_time()
    bar.step = start
    try:
        with bar.watching_newton():
            if p["mode"] == "dynamic":
                _dynamic_levels(setup, mech, f_unit, rec, bar, label, start)
            else:
                _static_levels(setup, mech, f_unit, rec, bar, label, warm, start)
    except PullError as err:
        err.states = rec.states
        raise
    finally:
        setup.last_worst_rotation = mech.worst_rotation
    t_, n1, n2 = frame(setup.tangent)
    attrs = {"realization": realization, "direction": direction, "experiment": token, "load_filament": setup.filament,
             "load_s": setup.s, "load_element": setup.element, "load_xi": setup.xi, "force_direction": v,
             "tangent": t_, "normal1": n1, "normal2": n2, "mode": p["mode"], "shell_um": p["shell"],
             "shell_frame": p["shell_frame"], "pin": p["pin"], "n_pinned_nodes": len(setup.pinned),
             "n_cluster_filaments": int(setup.in_cluster.sum()), "tol_res": p["tol_res"],
             "wall_time_s": _time.perf_counter() - t0,
             "wall_time_total_s": _time.perf_counter() - (refinement or {}).get("t0", t0),
             "refinement_rounds": (refinement or {}).get("rounds", 0), "prerefine": p["prerefine"],
             "refine_near_um": np.array(p["refine_near"], float),
             "cpu_time_total_s": _time.process_time() - (refinement or {}).get("c0", c0),
             "refined_filaments": np.array((refinement or {}).get("filaments", []), np.int64),
             "attribute_units": "load_s: um; force_direction, tangent, normal1, normal2: 1; shell_um: um; "
                                "wall_time_s, wall_time_total_s, cpu_time_total_s: s; refine_near_um: um; tol_res: relative to the force"}
    rec.check(rec.rows)
    finish_checks.finite_state(m, label)
    if p["mode"] == "dynamic":
        attrs["ramp_time_s"] = p["ramp_time"]
        net.time += p["ramp_time"]
    path = net.save(out_path, "pull", attrs, rec.groups())
    if p["mode"] == "dynamic":
        net.time -= p["ramp_time"]
    return path


def pull(run_dir, directions="all", config=None, progress=True, solver=None, force=False, realization=None):
    """Pulls of ``RUN_DIR/equilibrated.h5`` (``all``: the config's directions); list of output paths.

    Completed outputs are skipped unless ``force``; each file is written atomically at the end, and
    every finished level to ``pull_<experiment>.partial.h5`` (``pipelines/pull_record.py``), from
    which a killed pull resumes (``force``: from zero force).  A level that fails a finish check
    (``pipelines/finish_checks.py``) stops the pull before it is added to the partial.
    """
    run_dir = Path(run_dir)
    src = run_dir / EQUILIBRATED
    checkpoint.require(src, "equilibrate", "run netforce equilibrate")
    net, attrs, _ = load_network(src, "equilibrate", config)
    dirs = net.scene.pull["directions"] if directions in ("all", None) else \
        ([directions] if isinstance(directions, str) else list(directions))
    for d in dirs:
        experiment(d, "direction")  # ConfigError naming the bad one
    r = int(attrs.get("realization", 0)) if realization is None else realization
    todo = [d for d in dirs if force or not checkpoint.is_complete(run_dir / output_name(d), "pull")]
    for d in todo if force else ():
        pull_record.partial_path(run_dir / output_name(d)).unlink(missing_ok=True)
    _refuse_other_protocol(run_dir, [d for d in dirs if d not in todo], net.scene.pull["mode"])
    out = [run_dir / output_name(d) for d in dirs]
    equilibrium = net.model.state()
    for at in dict.fromkeys(experiment(d)[1] for d in todo):  # one set-up per load point, in order
        net.model.set_state(equilibrium)
        setup = PullSetup(net, solver, at)
        for _ in range(setup.p["prerefine"]):  # every element halved, re-equilibrated (refined_setup)
            setup = refined_setup(setup, range(len(net.model.filaments)))
        if setup.p["refine_near"]:
            setup = cached_local_setup(run_dir, setup, progress)
        for d in todo:
            if experiment(d)[1] == at:
                run_adaptive(setup, d, run_dir / output_name(d), r, progress)
    return out


def _refuse_other_protocol(run_dir, finished, mode):
    """ConfigError if a finished pull file to be skipped holds another ``mode`` than the one asked
    for: skipping it would pass a static pull off as a dynamic one (or back), e.g. when comparing
    the protocols in a campaign directory."""
    import h5py

    for d in finished:
        path = run_dir / output_name(d)
        with h5py.File(path, "r") as f:
            stored = str(f.attrs.get("mode", "static"))
        if stored != mode:
            raise ConfigError(f"pull.mode: {str(path)!r} already holds a complete {stored!r} pull and pull.mode is "
                              f"{mode!r}; pass --force to replace it, or pull in a copy of the run directory")


def run_adaptive(setup, direction, out_path, realization=0, progress=True):
    """``run_pull``, refining filaments that fold too tightly when a level cannot be converged.

    On a ``PullError`` the filaments with an element whose end-to-middle rotation |Psi| exceeds
    ``pull.refine_psi`` at the last converged level (or in the failed iterates) get their elements
    halved (``pipelines/network/refine.py``), the refined network is re-equilibrated at zero force
    from the equilibrated state, and the pull runs again on it; at most ``pull.refine_rounds``
    times.  The rerun keeps what the failed attempt learned: the solutions it reached, mapped onto
    the refined elements (exact centreline, ``mapped_states``), are offered as guesses; a level
    whose direct continuation step fails is solved from its guess before any step cut or
    relaxation (``_reach_level``).  (Tried first as the start of every level, the guesses were on
    another branch at paper scale and cost 25 failed iterations a level.)  Every recorded level is
    solved on the final discretization, which the output records.
    """
    p = setup.p
    refined_filaments, warm, rounds = [], (), []
    t0, c0 = _time.perf_counter(), _time.process_time()
    partial = pull_record.partial_path(out_path)
    source = pull_record.digest(setup, direction)
    point = pull_record.load(partial, source, progress)
    if point is not None:  # the recorded refinement rounds, redone (deterministic)
        for bad in point.rounds:
            setup = refined_setup(setup, bad)
            refined_filaments += bad
            rounds.append(bad)
        warm = point.warm
    for k in range(len(rounds), p["refine_rounds"] + 1):
        ck = pull_record.LevelCheckpoint(partial, source, direction, rounds, warm, setup.net.scene.raw)
        try:
            path = run_pull(setup, direction, out_path, realization, progress,
                            refinement={"rounds": k, "filaments": sorted(refined_filaments), "t0": t0, "c0": c0}, warm=warm,
                            resume=point, checkpoint=ck)
            partial.unlink(missing_ok=True)
            return path
        except PullError as err:
            point = None
            angles = element_rotation_angles(setup.model)
            if len(setup.last_worst_rotation) == len(angles):  # the failed iterates count too
                angles = np.maximum(angles, setup.last_worst_rotation)
            ef = setup.net.element_filament()
            bad = sorted(set(np.unique(ef[angles > p["refine_psi"]]).tolist()))
            if k == p["refine_rounds"] or not bad:
                raise PullError(f"{err} [after {k} refinement round(s); largest element rotation "
                                f"|Psi| = {angles.max():.3f} rad]") from None
            if progress:
                print(f"\n{direction}: {err}\n  refining filaments {bad} (|Psi| up to {angles.max():.2f} rad); "
                      f"the {len(getattr(err, 'states', []))} level(s) reached are offered as guesses", file=sys.stderr)
            refined_filaments += bad
            rounds.append(bad)
            new = refined_setup(setup, bad)
            warm = mapped_states(setup, new, bad, getattr(err, "states", []))
            setup = new


def mapped_states(old_setup, new_setup, filaments, states):
    """Guesses on ``new_setup``'s model (``filaments`` refined) from ``states`` of ``old_setup``'s.

    The coarse solution's displacement from its equilibrated state, both mapped onto the refined
    elements, is added to the refined network's own equilibrated state (rotations composed:
    ``q = q_k q_eq^-1 q_ref``), so that pinned and held fields keep their reference values.
    """
    old, new = old_setup.model, new_setup.model
    saved = old.state()

    def mapped(st):
        old.set_state(st)
        return refined_state(old, new, filaments)

    r_eq, t_eq, q_eq = mapped(old_setup.reference_state)
    r_ref, t_ref, q_ref = new_setup.reference_state
    out = []
    for st in states:
        r, t, q = mapped(st)
        q_new = _quat_mul(_quat_mul(q, q_eq * np.array([1.0, -1.0, -1.0, -1.0])), q_ref)
        out.append((r_ref + (r - r_eq), t_ref + (t - t_eq), q_new / np.linalg.norm(q_new, axis=1)[:, None]))
    old.set_state(saved)
    new.set_state(new_setup.reference_state)
    return out


def _quat_mul(p, q):
    """Hamilton products of unit quaternions (n, 4) = (w, x, y, z), row by row."""
    pw, px, py, pz = p.T
    qw, qx, qy, qz = q.T
    return np.stack([pw * qw - px * qx - py * qy - pz * qz, pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx, pw * qz + px * qy - py * qx + pz * qw], axis=1)


LOCAL_STAGE = "refine_near"  # checkpoint stage of the network refined near a load point


def local_setup_path(run_dir, at=None):
    return Path(run_dir) / ("refined_near.h5" if at is None else f"refined_near@{at}.h5")


def cached_local_setup(run_dir, setup, progress=False):
    """``locally_refined_setup`` computed once per equilibrated network and load point: the refined,
    re-equilibrated network is kept in ``RUN_DIR/refined_near[@AT].h5`` (its key: the equilibrium,
    the supports, the load point and the radii) and loaded by every later pull of that network.
    An exclusive ``flock`` on ``<file>.lock`` makes a concurrent pull of the same network wait for
    the one computing it instead of computing it twice."""
    import fcntl
    import hashlib
    from pipelines.network.state import Network
    h = hashlib.sha1(pull_record.digest(setup, "").encode())
    h.update(np.asarray(setup.p["refine_near"], float).tobytes())
    key, path = h.hexdigest(), local_setup_path(run_dir, setup.at)
    fd = os.open(path.with_name(path.name + ".lock"), os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        if path.is_file():
            try:
                net, attrs, _ = Network.load(path, setup.net.scene, LOCAL_STAGE)
            except ConfigError:  # partial, damaged or another stage's file: recomputed below
                attrs = {}
            if attrs.get("key") == key:
                return PullSetup(net, setup.solver, setup.at)
        new = locally_refined_setup(setup, setup.p["refine_near"], progress)
        new.net.save(path, LOCAL_STAGE, {"key": key, "refine_near_um": np.asarray(setup.p["refine_near"], float),
                                         "attribute_units": "refine_near_um: um"})
        return new
    finally:
        os.close(fd)  # releases the lock


def locally_refined_setup(setup, radii, progress=False):
    """A ``PullSetup`` on the network refined near the load point (``pull.refine_near``: radii, um;
    ``levels_near``), re-equilibrated at zero force once after all halvings."""
    levels = levels_near(setup.net, setup.load_point0, radii)
    setup.model.set_state(setup.reference_state)
    net = refined_levels(setup.net, levels)
    try:
        net, _, stats = nearest_equilibrium(net, setup.solver)
    except NewtonFailure as err:
        raise PullError(f"the network refined near the load point could not be re-equilibrated: {err}") from None
    if progress:
        counts = np.bincount(levels, minlength=len(radii) + 1)
        print(f"refined near the load point: filaments halved 0..{len(radii)} times: {counts.tolist()}; "
              f"{net.model.elements.n} elements; re-equilibrated in {stats['iterations']} Newton iteration(s)",
              file=sys.stderr)
    return PullSetup(net, setup.solver, setup.at)


def refined_setup(setup, filaments):
    """A ``PullSetup`` on the network with ``filaments`` refined, re-equilibrated at zero force.

    The refined state (the old equilibrium up to the triad interpolation error) is corrected by a
    regularized Newton solve first: it finds the equilibrium nearest to the old one, so that the
    old pull's displacements stay valid guesses (``mapped_states``); damped relaxation, which can
    drift along the soft modes of a floppy network, only if Newton fails."""
    setup.model.set_state(setup.reference_state)
    try:
        net, _, _ = refined_equilibrium(setup.net, filaments, setup.solver)
    except NewtonFailure as err:
        raise PullError(f"the refined network could not be re-equilibrated: {err}") from None
    return PullSetup(net, setup.solver, setup.at)

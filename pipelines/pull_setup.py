"""The set-up of a pull (``PullSetup``): the load point, its direction frame, the pinned shell, the
loaded cluster and its load-free parts, on one equilibrated network; shared by its experiments."""

import numpy as np

from beamfem import post
from beamfem.loads import PointLoad, external_forces
from beamfem.model import triad_from_tangent
from pipelines.config import ConfigError
from pipelines.load_path import carry, load_path
from pipelines.mechanics import Mechanics
from pipelines.network import components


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
        # converging iterates, the increment test by an estimate with the last factors
        # (docs/benchmarks.md, section 14)
        return Mechanics(self.net, self.fixed, solver=self.solver, element_kept=kept[0], link_kept=kept[1],
                         mixed=self.p["newton"] == "mixed", reuse_factors=self.p["reuse_factors"],
                         single=True, estimate_increment=True, tol_inc=self.p["tol_inc"])

    def carry(self):
        """Move the load-free parts rigidly with their attachments (a no-op without pruning)."""
        if self.path is not None:
            carry(self.model, self.net.crosslinks, self.path, self.reference_state)

    def unit_force_vector(self, direction):
        v = direction_vector(direction, self.tangent)
        f, _ = external_forces(self.model, [PointLoad(self.element, self.xi, v, np.zeros(3))], 1.0)
        return v, f

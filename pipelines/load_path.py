"""Which parts of a pulled network carry no load, and how they follow the rest rigidly.

Static pull: the only external loads are the point force (on the *load element*) and the support
reactions (at the pinned nodes, all tied to one *ground* vertex).  Take the graph whose vertices
are the filament elements of the loaded cluster, its boundary nodes, its crosslinks and the ground,
with an edge from every element to each of its two boundary nodes, two edges per crosslink (one to
each of its elements) and one edge from every pinned node to the ground.

A *bridge* of that graph (an edge whose removal disconnects it) separates it into two sides.  If
one side holds neither the load element nor the ground, the free-body diagram of that side has a
single cut, so the force and moment through the bridge are zero: the whole side is load-free.  In
the tree of 2-edge-connected components joined by bridges, the components on the path from the
load's component to the ground's component are kept; every subtree hanging off that path is
load-free (dangling filament ends beyond their last crosslink, filaments or clusters hanging on a
single crosslink, ...).

A load-free subtree hanging on a *crosslink* (or only on the supports) stays in equilibrium under
any rigid motion of its attachment (objectivity of the elements), so it is not solved: its elements
and crosslinks are left out of the residual and tangent, its own nodes are held, and it is moved
with the rigid motion of the crosslink's spot on the kept element (a point whose position and triad
are fully determined by the kept element): ``x = p + R (x0 + o - p0) - o``, ``t = R t0``,
``q = R q0`` with ``R = Lambda Lambda_0^T`` of the spot and ``o`` the periodic image offset of the
subtree's coordinates relative to it.  This is exact for a static solve (not for the viscous ramp,
where the subtree's drag loads the network; tested against the full solve).

A subtree hanging on a filament *node* (a dangling filament end beyond its last crosslink) is kept
in the solve: the node carries position, tangent and triad as independent DOFs, and the shear strain
of the kept element at that node (Gamma = Lambda^T r' - Gamma_0, continuous through the node in
the Hermite element although the continuum force jumps to zero there) strains the dangling element
too, so in the discrete model it does carry a (small, discretization-level) load.  Subtrees beyond
it that hang on crosslinks are still pruned.
"""
from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from beamfem import _rotations as rot
from beamfem.elements import _hsr_kernels as hk
from beamfem.elements import _link_kernels as lk

GROUND = ("ground",)


@dataclass
class LoadFreePart:
    """A load-free subtree: its elements, crosslinks, own nodes, image offsets, attachment.

    attachment: ("spot", element, xi) (the crosslink's spot on the kept element) | ("ground",) (a
    part hanging only on the supports: it does not move); ``element_offset``: element id -> (3,)
    um, added to that element's stored coordinates to bring them next to the attachment (elements
    of one part sit in different periodic images only through crosslinks with a shift).
    """
    attachment: tuple
    elements: np.ndarray
    links: np.ndarray
    nodes: np.ndarray
    element_offset: dict = field(default_factory=dict)


@dataclass
class LoadPath:
    """Kept/pruned masks of elements (ne,) and crosslinks (nl,), and the load-free parts."""
    element_kept: np.ndarray
    link_kept: np.ndarray
    parts: list
    held_nodes: np.ndarray  # nodes of pruned elements that no kept element shares


def _graph(model, links, elements, load_element, pinned_nodes):
    el = set(int(e) for e in elements)
    g = nx.Graph()
    g.add_node(GROUND)
    for e in el:
        for n in model.elements.nodes[e, :2]:
            g.add_edge(("e", e), ("n", int(n)), kind="node")
    for k in range(links.n):
        a, b = (int(x) for x in links.elem[k])
        if a in el and b in el:
            g.add_edge(("e", a), ("l", k), kind="link", side=0)
            g.add_edge(("l", k), ("e", b), kind="link", side=1)
    for n in pinned_nodes:
        if ("n", int(n)) in g:
            g.add_edge(("n", int(n)), GROUND, kind="ground")
    if ("e", int(load_element)) not in g:
        raise ValueError(f"load element {load_element} is not among the cluster's elements")
    return g


def load_path(model, links, elements, load_element, pinned_nodes):
    """Split the cluster (element ids ``elements``) into the kept load path and load-free parts."""
    g = _graph(model, links, elements, load_element, pinned_nodes)
    bridges = list(nx.bridges(g))
    h = g.copy()
    h.remove_edges_from(bridges)
    comp = {}
    for i, c in enumerate(nx.connected_components(h)):
        for v in c:
            comp[v] = i
    tree = nx.Graph()
    tree.add_nodes_from(set(comp.values()))
    for u, v in bridges:
        tree.add_edge(comp[u], comp[v], bridge=(u, v))
    path = nx.shortest_path(tree, comp[("e", int(load_element))], comp[GROUND])
    parts, seen, queue = [], set(path), list(path)
    while queue:  # walk out from the load path; node-attached subtrees are kept and walked through
        cu = queue.pop()
        for cv in tree.neighbors(cu):
            if cv in seen:
                continue
            seen.add(cv)
            u, v = tree.edges[cu, cv]["bridge"]
            if comp[u] != cu:
                u, v = v, u
            if _node_bridge(u, v):
                queue.append(cv)
                continue
            sub = nx.node_connected_component(_cut(tree, cu, cv), cv)
            seen |= sub
            members = [x for x in comp if comp[x] in sub]
            parts.append(_part(model, links, g, u, v, members))
    ne, nl = model.elements.n, links.n
    element_kept = np.zeros(ne, bool)
    element_kept[[int(e) for e in elements]] = True
    link_kept = np.zeros(nl, bool)
    for k in range(nl):
        a, b = links.elem[k]
        link_kept[k] = element_kept[a] and element_kept[b]
    for p in parts:
        element_kept[p.elements] = False
        link_kept[p.links] = False
    kept_nodes = set(model.elements.nodes[element_kept].ravel().tolist())
    for p in parts:
        p.nodes = np.array([n for n in p.nodes if n not in kept_nodes], np.int64)
    held = np.unique(np.concatenate([p.nodes for p in parts])) if parts else np.zeros(0, np.int64)
    return LoadPath(element_kept, link_kept, parts, held)


def _node_bridge(u, v):
    """A bridge at a filament node: not load-free in the discrete model (see the module docstring).
    The edge from the ground to a pinned node is not one: what hangs on it only hangs on a pin."""
    return u != GROUND and (u[0] == "n" or v[0] == "n")


def _cut(tree, cu, cv):
    t = tree.copy()
    t.remove_edge(cu, cv)
    return t


def _part(model, links, g, u, v, members):
    """The load-free part on side ``v`` of the bridge (u, v), u on the kept side."""
    elements = np.array(sorted(x[1] for x in members if x[0] == "e"), np.int64)
    lks = np.array(sorted(x[1] for x in members if x[0] == "l"), np.int64)
    if u == GROUND:
        attachment = GROUND
    else:  # a kept element and a crosslink hanging on it
        k = v[1]
        side = 0 if int(links.elem[k, 0]) == u[1] else 1
        attachment = ("spot", int(u[1]), float(links.xi[k, side]))
    offsets = _offsets(links, g, u, v, set(members))
    nodes = set(int(n) for e in elements for n in model.elements.nodes[e])
    return LoadFreePart(attachment, elements, lks, np.array(sorted(nodes), np.int64), offsets)


def _offsets(links, g, u, v, members):
    """Image offset of every element of the part relative to the kept vertex u (BFS over the part)."""
    off = {u: np.zeros(3), v: _shift_along(links, g, u, v)}
    queue = [(u, v)]
    out = {}
    while queue:
        a, b = queue.pop()
        if b[0] == "e":
            out[b[1]] = off[b]
        for c in g.neighbors(b):
            if c == a or c not in members or c in off:
                continue
            off[c] = off[b] + _shift_along(links, g, b, c)
            queue.append((b, c))
    return out


def _shift_along(links, g, a, b):
    """Offset increment from vertex a to vertex b: a link's spot b is imaged by +shift (from side 0)."""
    data = g.edges[a, b]
    if data["kind"] != "link":
        return np.zeros(3)
    k = a[1] if a[0] == "l" else b[1]
    s = np.asarray(links.shift[k], float)
    going_out = a[0] == "l"  # from the link vertex to its element on side data["side"]
    if going_out:
        return s if data["side"] == 1 else np.zeros(3)
    return -s if data["side"] == 1 else np.zeros(3)


def _attachment_pose(model, links, attachment, state):
    """Position (3,) and rotation matrix (3, 3) of the attachment in ``state`` = (r, t, q)."""
    r, t, q = state
    if attachment[0] == "spot":
        e, xi = attachment[1], attachment[2]
        x, q1, q2, q3 = hk.gather(r, t, q, model.elements.nodes[e])
        p, qs = lk.spot_state(x, q1, q2, q3, model.elements.l[e], xi)
        return np.asarray(p), rot.rotmat_from_quat(np.asarray(qs))
    return np.zeros(3), np.eye(3)


def carry(model, links, path, reference):
    """Move every load-free part rigidly with its attachment, from its state in ``reference``."""
    r0, t0, q0 = reference
    now = (model.node_r, model.node_t, model.node_q)
    for part in path.parts:
        p0, L0 = _attachment_pose(model, links, part.attachment, reference)
        p1, L1 = _attachment_pose(model, links, part.attachment, now)
        R = L1 @ L0.T
        qR = rot.quat_from_rotmat(R)
        off = np.zeros((len(model.node_r), 3))
        for e, o in part.element_offset.items():
            off[model.elements.nodes[e]] = o
        n = part.nodes
        b = n[model.node_boundary[n]]
        model.node_r[b] = p1 + (r0[b] + off[b] - p0) @ R.T - off[b]
        model.node_t[b] = t0[b] @ R.T
        for i in n:
            qi = rot.quat_mul(qR, q0[i].copy())
            model.node_q[i] = qi / np.linalg.norm(qi)

"""h-refinement of whole filaments of a network: every element split in two at xi = 0.

Used by ``netforce pull`` when a load level cannot be converged because a filament folds more
tightly than its elements can represent: the triad interpolation of an HSR element about its
middle node, ``Lambda(xi) = Lambda_3 exp(L1 Psi_1 + L2 Psi_2)``, needs ``|Psi_i| < pi`` (the log map
``Psi_i = log(Lambda_3^T Lambda_i)`` is singular there), i.e. less than pi of rotation over half an
element (0.5 um at the paper's discretization).  Halving the elements of the filaments that come
close (``|Psi| > psi_refine``) halves their angles.

The refined filament keeps its reference (straight, stress-free) geometry; its current state is
interpolated from the old elements: a new boundary node at old xi = 0 gets ``r(0)``, the tangent
DOF ``t = (dr/dxi)(0) * 2 / l`` (so that both halves, of reference length l/2, reproduce the old
cubic centreline exactly) and the triad ``Lambda(0) = Lambda_3``; the new middle nodes at xi = -1/2,
+1/2 get ``Lambda(-1/2)``, ``Lambda(+1/2)``.  The centreline is reproduced exactly, the triad field
to the interpolation error of the old element, so the refined network is re-equilibrated before use.
Crosslinks keep their joints, lengths and shifts; their element coordinates are mapped (xi <= 0 to
the left half, ``xi' = 2 xi + 1``; else ``xi' = 2 xi - 1``); binding spots are rebuilt (same spots,
same order), so linker bonds stay valid.
"""
import numpy as np

from beamfem import _rotations as rot
from beamfem.elements import _hsr_kernels as hk
from beamfem.model import BeamModel


def element_rotation_angles(model):
    """Largest end-to-middle relative rotation |Psi_i| of every element (ne,), rad."""
    q, n = model.node_q, model.elements.nodes
    out = np.zeros(len(n))
    for j in (0, 1):
        c = np.abs(np.einsum("ij,ij->i", q[n[:, 2]], q[n[:, j]]))
        out = np.maximum(out, 2.0 * np.arccos(np.clip(c, 0.0, 1.0)))
    return out


def levels_near(net, point, radii):
    """Halvings of every filament (nf,) for refinement near ``point`` (um, unwrapped frame).

    ``radii`` (um): a filament is halved once for every radius r_k within which one of its boundary
    nodes lies (distance to ``point``, minimum image in the periodic box): with radii (3, 2, 1) a
    filament that comes within 1 um is halved three times, one that comes within 2.5 um once, one
    that stays farther than 3 um not at all.
    """
    m, box = net.model, net.scene.box
    d = m.node_r - np.asarray(point, float)
    d -= box * np.round(d / box)
    dist = np.where(m.node_boundary, np.linalg.norm(d, axis=1), np.inf)
    closest = np.array([dist[np.unique(m.elements.nodes[f.elements, :2])].min() for f in m.filaments])
    return (closest[:, None] < np.asarray(radii, float)[None, :]).sum(axis=1)


def refined_levels(net, levels):
    """``net`` with filament f's elements halved ``levels[f]`` times (``refined`` applied level by
    level; the current state is carried over exactly on the centreline, see the module docstring)."""
    levels = np.asarray(levels, int)
    for k in range(1, int(levels.max(initial=0)) + 1):
        net, _ = refined(net, np.nonzero(levels >= k)[0])
    return net


def refined(net, filaments):
    """A new ``Network`` with the elements of ``filaments`` split in two (see the module docstring)."""
    old = net.model
    filaments = sorted(set(int(f) for f in filaments))
    n_el = np.array(net.n_elements, int).copy()
    n_el[filaments] *= 2
    polylines = [np.array(e) for e in net.endpoints]
    stations = old.stations()
    for f in filaments:
        if stations[f] is not None:  # each element split at its middle
            b = stations[f]
            stations[f] = np.insert(b, np.arange(1, len(b)), 0.5 * (b[:-1] + b[1:]))
    new = BeamModel.from_polylines(polylines, n_el, net.scene.stiffness, stations)
    refined_state(old, new, filaments)
    emap = {}  # old element -> (new left-half element, new right-half element or None)
    for f, (fo, fn) in enumerate(zip(old.filaments, new.filaments)):
        if f in filaments:
            for k, e in enumerate(fo.elements):
                emap[int(e)] = (int(fn.elements[2 * k]), int(fn.elements[2 * k + 1]))
        else:
            for e, e2 in zip(fo.elements, fn.elements):
                emap[int(e)] = (int(e2), None)
    cl = net.crosslinks
    out = _rebuilt(net, new, n_el, lambda k, j: map_point(emap, int(cl.elem[k, j]), float(cl.xi[k, j])))
    return out, emap


def _rebuilt(net, new, n_el, point_of):
    """The ``Network`` of ``net`` on the new model ``new`` (``n_el`` elements per filament, its
    state already written): linkers, time and crosslink joints kept, crosslink end (k, j) at the
    new (element, xi) ``point_of(k, j)``; the binding spots must come out the same."""
    from pipelines.network.state import Network
    out = Network._assemble_parts(net.scene, new, np.array(net.endpoints), n_el)
    out.linkers, out.link_of_linker = net.linkers, net.link_of_linker.copy()
    out.time, out.step = net.time, net.step
    cl, c2 = net.crosslinks, out.crosslinks
    elem, xi = cl.elem.copy(), cl.xi.copy()
    for k in range(cl.n):
        for j in range(2):
            elem[k, j], xi[k, j] = point_of(k, j)
    c2.elem, c2.xi, c2.Q, c2.shift, c2.L0 = elem, xi, cl.Q.copy(), cl.shift.copy(), cl.L0.copy()
    if not (np.array_equal(out.spots.filament, net.spots.filament) and np.allclose(out.spots.s, net.spots.s)):
        raise RuntimeError("the new elements changed the binding spots")  # bonds refer to spot ids
    return out


def refined_state(old, new, filaments):
    """Write the current state of model ``old`` into ``new``, its refinement of ``filaments``
    (``refined``), and return it (``BeamModel.state()``): copied on the other filaments, split as
    in the module docstring on these."""
    filaments = set(int(f) for f in filaments)
    for f, (fo, fn) in enumerate(zip(old.filaments, new.filaments)):
        (_split_state if f in filaments else _copy_state)(old, fo, new, fn)
    return new.state()


def map_point(emap, e, xi):
    """(element, xi) of a point of old element e in the refined model."""
    left, right = emap[e]
    if right is None:
        return left, xi
    return (left, 2.0 * xi + 1.0) if xi <= 0.0 else (right, 2.0 * xi - 1.0)


def _nodes_of(model, fil):
    """Node ids of a filament in order along it: b0, m0, b1, m1, ..., b_ne (from_polylines layout)."""
    n = model.elements.nodes[fil.elements]
    order = [int(n[0, 0])]
    for left, right, mid in n:
        order += [int(mid), int(right)]
    return np.array(order)


def _copy_state(old, fo, new, fn):
    a, b = _nodes_of(old, fo), _nodes_of(new, fn)
    new.node_r[b], new.node_t[b], new.node_q[b] = old.node_r[a], old.node_t[a], old.node_q[a]


def _split_state(old, fo, new, fn):
    a, b = _nodes_of(old, fo), _nodes_of(new, fn)
    el = old.elements
    for k, e in enumerate(fo.elements):
        x, q1, q2, q3 = hk.gather(old.node_r, old.node_t, old.node_q, el.nodes[e])
        l = el.l[e]
        # new nodes of old element k: b[4k] (= old left), b[4k+1] (mid of left half), b[4k+2] (old
        # xi = 0, a boundary node), b[4k+3] (mid of right half), b[4k+4] (= old right)
        for j, xi in zip(range(5), (-1.0, -0.5, 0.0, 0.5, 1.0)):
            node = b[4 * k + j]
            r, drdxi, lam = hk.point_state(x, q1, q2, q3, l, xi, 1.0)
            if j in (0, 4):
                src = a[2 * k] if j == 0 else a[2 * k + 2]
                new.node_r[node], new.node_t[node], new.node_q[node] = old.node_r[src], old.node_t[src], old.node_q[src]
                continue
            q = rot.quat_from_rotmat(np.ascontiguousarray(lam))
            new.node_q[node] = q / np.linalg.norm(q)
            if j == 2:
                new.node_r[node] = r
                new.node_t[node] = drdxi * 2.0 / l


def crosslink_stations(net, min_gap, topo=None):
    """Per filament (``BeamModel.stations`` layout): its element boundaries with a boundary added
    at every crosslink attachment point farther than ``min_gap`` (um) from the boundaries kept so
    far; the filament's own entry (None for equal elements) where none is added.  ``topo``:
    ``net.crosslink_topology()`` if the caller has it."""
    m = net.model
    topo = net.crosslink_topology() if topo is None else topo
    old = m.stations()
    out = []
    for f, fil in enumerate(m.filaments):
        b = np.append(fil.s_start, fil.length)
        added = False
        for s in np.sort(topo["s"][topo["filament"] == f]):
            k = int(np.searchsorted(b, s))
            gap = min(s - b[k - 1] if k > 0 else np.inf, b[k] - s if k < len(b) else np.inf)
            if gap > min_gap:
                b = np.insert(b, k, s)
                added = True
        out.append(b if added else old[f])
    return out


def with_crosslink_nodes(net, min_gap):
    """A new ``Network`` with a node at every crosslink attachment point (``crosslink_stations``):
    a crosslink between element nodes sits on a node, where the elements' interpolation of the
    centreline and the triads (cubic, exact for a load-free segment of a straight beam) is not
    strained across the point load.  The current state is interpolated from the old elements
    (exact on the centreline, the triads to the old interpolation error: re-equilibrate before
    use); crosslinks and binding spots keep their arc lengths."""
    old = net.model
    topo = net.crosslink_topology()
    stations = crosslink_stations(net, min_gap, topo)
    n_el = np.array([len(old.filaments[f].elements) if b is None else len(b) - 1 for f, b in enumerate(stations)])
    new = BeamModel.from_polylines([np.array(e) for e in net.endpoints], n_el, net.scene.stiffness, stations)
    for f, (fo, fn) in enumerate(zip(old.filaments, new.filaments)):
        if len(fo.elements) == len(fn.elements):
            _copy_state(old, fo, new, fn)
        else:
            _resampled_state(old, f, new, fn)
    return _rebuilt(net, new, n_el, lambda k, j: new.locate(int(topo["filament"][k, j]), float(topo["s"][k, j])))


def _resampled_state(old, f, new, fn):
    """The state of filament ``f`` of ``old`` written onto its new elements ``fn`` (other
    boundaries): a boundary node that is an old one is copied, any other node gets the old
    element's interpolation at its arc length (``r``, ``t = dr/ds``, the triad)."""
    fo = old.filaments[f]
    a, b = _nodes_of(old, fo), _nodes_of(new, fn)
    s_old = np.append(fo.s_start, fo.length)
    s_new = np.append(fn.s_start, fn.length)
    mids = 0.5 * (s_new[:-1] + s_new[1:])
    stations = np.empty(len(b))
    stations[0::2], stations[1::2] = s_new, mids
    el = old.elements
    for node, s, boundary in zip(b, stations, np.arange(len(b)) % 2 == 0):
        if boundary:
            hit = np.nonzero(np.abs(s_old - s) <= 1e-12 * fo.length)[0]
            if hit.size:
                src = a[2 * hit[0]]
                new.node_r[node], new.node_t[node], new.node_q[node] = old.node_r[src], old.node_t[src], old.node_q[src]
                continue
        e, x_i = old.locate(f, float(s))
        x, q1, q2, q3 = hk.gather(old.node_r, old.node_t, old.node_q, el.nodes[e])
        r, drdxi, lam = hk.point_state(x, q1, q2, q3, el.l[e], x_i, 1.0)
        q = rot.quat_from_rotmat(np.ascontiguousarray(lam))
        new.node_q[node] = q / np.linalg.norm(q)
        if boundary:
            new.node_r[node], new.node_t[node] = r, drdxi * 2.0 / el.l[e]

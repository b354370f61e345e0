"""3D pictures (pyvista, off-screen) and ParaView files of network states.

Filaments are drawn unbroken, in the stored *unwrapped* coordinates (a filament that crosses a box
face pokes out of the box rather than being cut), each element as one polyline cell: the cubic
Hermite centreline r(xi) = N1 r1 + l/2 N2 t1 + N3 r2 + l/2 N4 t2 sampled at ``samples`` points
where nodal tangents are stored (assembled/equilibrated checkpoints, the last level of a pull),
otherwise the chord between the element's two boundary nodes (intermediate pull levels store
displacements only).  Crosslinks are straight segments from the spot on filament a to the spot on
filament b plus the crosslink's periodic shift.

Cell data (``.vtp``): filaments ``filament``, ``element``, ``axial_force_pN``, ``energy_aJ``;
crosslinks ``force_pN`` (magnitude of N, Q2, Q3).  Off-screen rendering uses VTK's EGL/OSMesa
render window (``pyvista.OFF_SCREEN = True``; no X server needed).
"""
import os
from pathlib import Path

import numpy as np

from pipelines import checkpoint
from pipelines.config import ConfigError


def _pv():
    import pyvista as pv
    pv.OFF_SCREEN = True
    return pv


def hermite_points(r1, t1, r2, t2, l, xi):
    """Centreline points (n_el, n_xi, 3) of Hermite elements at parameters ``xi``."""
    from beamfem.elements._hsr_kernels import hermite
    N1, N2, N3, N4 = np.array([hermite(float(x)) for x in np.atleast_1d(xi)]).T
    h = (np.asarray(l, float) / 2)[:, None, None]
    return (N1[None, :, None] * r1[:, None] + h * N2[None, :, None] * t1[:, None]
            + N3[None, :, None] * r2[:, None] + h * N4[None, :, None] * t2[:, None])


class State:
    """Geometry and fields of one network state (from any checkpoint)."""

    def __init__(self, groups, node_r, node_t=None, axial=None, energy=None, link_force=None, title=""):
        f = groups["filaments"]
        self.nodes = np.asarray(f["element_nodes"], int)
        self.l = np.asarray(f["element_length"], float)
        self.element_filament = np.asarray(f["element_filament"], int)
        self.box = np.asarray(groups["box"]["edges"], float)
        self.cl = groups["crosslinks"]
        self.node_r = np.asarray(node_r, float)
        self.node_t = None if node_t is None else np.asarray(node_t, float)
        ne = len(self.nodes)
        self.axial = np.zeros(ne) if axial is None else np.asarray(axial, float)
        self.energy = np.zeros(ne) if energy is None else np.asarray(energy, float)
        ncl = len(np.asarray(self.cl["reference_length"]))
        self.link_force = np.zeros(ncl) if link_force is None else np.asarray(link_force, float)
        self.title = title

    def element_points(self, samples=8):
        n = self.nodes
        r1, r2 = self.node_r[n[:, 0]], self.node_r[n[:, 1]]
        if self.node_t is None or samples <= 2:
            return np.stack([r1, r2], axis=1)
        return hermite_points(r1, self.node_t[n[:, 0]], r2, self.node_t[n[:, 1]], self.l,
                              np.linspace(-1, 1, samples))

    def point_at(self, elem, xi):
        n = self.nodes[elem]
        r1, r2 = self.node_r[n[:, 0]], self.node_r[n[:, 1]]
        if self.node_t is None:
            return 0.5 * (1 - xi)[:, None] * r1 + 0.5 * (1 + xi)[:, None] * r2
        out = np.empty((len(elem), 3))
        for i, (e, x) in enumerate(zip(elem, xi)):
            out[i] = hermite_points(r1[i:i + 1], self.node_t[n[i:i + 1, 0]], r2[i:i + 1],
                                    self.node_t[n[i:i + 1, 1]], self.l[e:e + 1], [x])[0, 0]
        return out

    def crosslink_segments(self):
        el = np.asarray(self.cl["element"], int).reshape(-1, 2)
        xi = np.asarray(self.cl["xi"], float).reshape(-1, 2)
        if len(el) == 0:
            return np.zeros((0, 2, 3))
        a = self.point_at(el[:, 0], xi[:, 0])
        b = self.point_at(el[:, 1], xi[:, 1]) + np.asarray(self.cl["shift"], float).reshape(-1, 3)
        return np.stack([a, b], axis=1)


def _lines_polydata(segments_points):
    """PolyData with one polyline cell per row of ``segments_points`` (n, k, 3)."""
    pv = _pv()
    n, k, _ = segments_points.shape
    pts = segments_points.reshape(-1, 3)
    cells = np.hstack([np.full((n, 1), k), np.arange(n * k).reshape(n, k)]).ravel()
    return pv.PolyData(pts, lines=cells) if n else pv.PolyData()


def filament_polydata(state, mask=None, samples=8):
    pts = state.element_points(samples)
    idx = np.arange(len(pts)) if mask is None else np.nonzero(mask)[0]
    pd = _lines_polydata(pts[idx])
    if len(idx):
        pd.cell_data["element"] = idx
        pd.cell_data["filament"] = state.element_filament[idx]
        pd.cell_data["axial_force_pN"] = state.axial[idx]
        pd.cell_data["energy_aJ"] = state.energy[idx]
    return pd


def crosslink_polydata(state, mask=None):
    seg = state.crosslink_segments()
    idx = np.arange(len(seg)) if mask is None else np.nonzero(mask)[0]
    pd = _lines_polydata(seg[idx])
    if len(idx):
        pd.cell_data["crosslink"] = idx
        pd.cell_data["force_pN"] = state.link_force[idx]
    return pd


def state_from_file(path, level=None, force=None):
    """A ``State`` from an assembled/equilibrated checkpoint or a pull file (a level: index or force)."""
    attrs, g = checkpoint.read(path)
    stage = str(attrs["stage"])
    f = g["filaments"]
    if stage != "pull":
        if level is not None or force is not None:
            raise ConfigError(f"--level/--force apply to pull files; {str(path)!r} holds stage {stage!r}")
        ref = _reference_fields(path, g)
        return State(g, f["node_position"], f["node_tangent"], *ref, title=f"{Path(path).name} ({stage})")
    L = g["levels"]
    F = np.asarray(L["force_pN"], float)
    if force is not None:
        k = int(np.argmin(np.abs(F - force)))
        if abs(F[k] - force) > 1e-6 * max(force, 1e-12):
            raise ConfigError(f"force {force:g} pN not recorded in {str(path)!r} (levels: {F.tolist()})")
    elif level is not None:
        k = int(level) if int(level) >= 0 else len(F) + int(level)
        if not 0 <= k < len(F):
            raise ConfigError(f"level {level} out of range: {str(path)!r} has {len(F)} levels")
    else:
        k = len(F) - 1
    r = np.asarray(g["reference"]["node_position"], float) + np.asarray(L["node_displacement"][k], float)
    t = f["node_tangent"] if k == len(F) - 1 else None
    lf = np.linalg.norm(np.asarray(L["crosslink_force"][k], float).reshape(-1, 3), axis=1)
    return State(g, r, t, L["element_axial_force"][k], np.asarray(L["element_energy"][k]).sum(axis=-1), lf,
                 title=f"{Path(path).name} {attrs['direction']} F = {F[k]:g} pN")


def _reference_fields(path, g):
    """Axial force / energy / crosslink force of a checkpoint computed from the state (best effort)."""
    try:
        from beamfem import post
        from pipelines.equilibrate import load_network
        from pipelines.mechanics import Mechanics
        attrs, _ = checkpoint.read(path)
        net, _, _ = load_network(path, str(attrs["stage"]))
        m = net.model
        mech = Mechanics(net)
        lf = np.linalg.norm(mech.links.forces()[1], axis=1) if mech.links.n else None
        return post.element_centre_axial_force(m), m.element_energies().sum(axis=1), lf
    except Exception:  # noqa: BLE001 - pictures without fields are still pictures
        return None, None, None


def box_outline(box, inset=0.0):
    pv = _pv()
    lo, hi = np.full(3, inset), np.asarray(box, float) - inset
    return pv.Box(bounds=(lo[0], hi[0], lo[1], hi[1], lo[2], hi[2])).outline()


def _plotter(size=(1200, 1000)):
    pv = _pv()
    p = pv.Plotter(off_screen=True, window_size=list(size))
    p.set_background("white")
    return p


def _finish(p, png, view="iso"):
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    p.camera_position = view
    p.camera.zoom(1.2)
    p.screenshot(str(png))
    p.close()
    return png


def render_state(state, out_prefix, color_by="axial_force_pN", png=True, shell=None):
    """``<prefix>_filaments.vtp``, ``<prefix>_crosslinks.vtp`` and (``png``) ``<prefix>.png``."""
    out_prefix = Path(out_prefix)
    out_prefix.parent.mkdir(parents=True, exist_ok=True)
    fil = filament_polydata(state)
    cl = crosslink_polydata(state)
    files = [out_prefix.with_name(out_prefix.name + "_filaments.vtp"),
             out_prefix.with_name(out_prefix.name + "_crosslinks.vtp")]
    fil.save(str(files[0]))
    cl.save(str(files[1]))
    if png:
        p = _plotter()
        if fil.n_cells:
            vals = fil.cell_data[color_by]
            lim = float(np.percentile(np.abs(vals), 99)) or 1.0
            p.add_mesh(fil, scalars=color_by, cmap="coolwarm", clim=[-lim, lim], line_width=3,
                       render_lines_as_tubes=True, scalar_bar_args={"title": color_by.replace("_", " ")})
        if cl.n_cells:
            p.add_mesh(cl, color="magenta", line_width=2)
        p.add_mesh(box_outline(state.box), color="black")
        if shell:
            p.add_mesh(box_outline(state.box, shell), color="saddlebrown")
        p.add_text(state.title, font_size=10, color="black")
        files.append(_finish(p, out_prefix.with_name(out_prefix.name + ".png")))
    return files


def render_file(path, out_prefix=None, level=None, force=None, png=True):
    """``netforce render FILE``: PNG and .vtp files next to FILE (or at ``out_prefix``)."""
    state = state_from_file(path, level, force)
    if out_prefix is None:
        stem = Path(path).with_suffix("")
        suffix = "" if level is None and force is None else (f"_F{force:g}" if force is not None else f"_L{level}")
        out_prefix = stem.with_name(stem.name + suffix)
    attrs, _ = checkpoint.read(path)
    shell = float(attrs["shell_um"]) if "shell_um" in attrs else None
    return render_state(state, out_prefix, png=png, shell=shell)


CHAIN_COLORS = {0.75: "red", 0.25: "blue", 0.075: "green"}
OVERLAY_COLORS = ("red", "blue", "green", "orange", "purple", "cyan")


def pull_state(pull, level):
    k = level
    r = np.asarray(pull.reference["node_position"], float) + np.asarray(pull.levels["node_displacement"][k], float)
    t = pull.network["filaments"]["node_tangent"] if k == len(pull.force) - 1 else None
    lf = np.linalg.norm(np.asarray(pull.levels["crosslink_force"][k], float).reshape(-1, 3), axis=1)
    return State(pull.network, r, t, pull.levels["element_axial_force"][k],
                 np.asarray(pull.levels["element_energy"][k]).sum(axis=-1), lf,
                 title=f"{pull.run} {pull.direction} F = {pull.force[k]:g} pN")


def render_chains(pull, level, out_prefix, thresholds=(0.075, 0.25, 0.75), crosslink_pN=8.0, png=True):
    """Force chains of one pull (Fig. 6A/B): elements above each threshold and loaded crosslinks.

    Writes ``<prefix>_all.vtp`` (every element with its energy), ``<prefix>_chain_<thr>.vtp`` per
    threshold, ``<prefix>_loaded_crosslinks.vtp`` and the PNGs ``<prefix>.png`` (chains among the
    other filaments, grey) and ``<prefix>_chains_only.png`` (chains and loaded crosslinks only)."""
    out_prefix = Path(out_prefix)
    out_prefix.parent.mkdir(parents=True, exist_ok=True)
    st = pull_state(pull, level)
    files = []
    allpd = filament_polydata(st)
    files.append(out_prefix.with_name(out_prefix.name + "_all.vtp"))
    allpd.save(str(files[-1]))
    chains = {}
    for t in sorted(thresholds):
        pd = filament_polydata(st, st.energy > t)
        chains[t] = pd
        files.append(out_prefix.with_name(out_prefix.name + f"_chain_{t:g}aJ.vtp"))
        pd.save(str(files[-1]))
    links = crosslink_polydata(st, st.link_force > crosslink_pN)
    files.append(out_prefix.with_name(out_prefix.name + "_loaded_crosslinks.vtp"))
    links.save(str(files[-1]))
    if not png:
        return files
    for name, background in (("", True), ("_chains_only", False)):
        p = _plotter()
        if background and allpd.n_cells:
            p.add_mesh(allpd, color="lightgray", line_width=1)
        for i, t in enumerate(sorted(thresholds)):
            if chains[t].n_cells:
                c = CHAIN_COLORS.get(t, OVERLAY_COLORS[i % len(OVERLAY_COLORS)])
                p.add_mesh(chains[t], color=c, line_width=3 + 2 * i, render_lines_as_tubes=True,
                           label=f"E_el > {t:g} aJ")
        if not background and links.n_cells:
            p.add_mesh(links, color="hotpink", line_width=4, render_lines_as_tubes=True,
                       label=f"crosslinks > {crosslink_pN:g} pN")
        p.add_mesh(box_outline(st.box), color="black")
        p.add_text(st.title, font_size=10, color="black")
        if any(c.n_cells for c in chains.values()) or (links.n_cells and not background):
            p.add_legend(bcolor="white")
        files.append(_finish(p, out_prefix.with_name(out_prefix.name + name + ".png"),
                             view="iso" if background else "xy"))
    return files


def render_overlay(pulls, levels, out_prefix, threshold=0.1, png=True):
    """Chains (energy > ``threshold`` aJ) of several pulls of one network overlaid, a colour each (Fig. 6C)."""
    out_prefix = Path(out_prefix)
    out_prefix.parent.mkdir(parents=True, exist_ok=True)
    files, parts = [], []
    for i, (pull, k) in enumerate(zip(pulls, levels)):
        st = pull_state(pull, k)
        pd = filament_polydata(st, st.energy > threshold)
        files.append(out_prefix.with_name(out_prefix.name + f"_{pull.direction}.vtp"))
        pd.save(str(files[-1]))
        parts.append((pd, st, pull))
    if png:
        p = _plotter()
        base = filament_polydata(parts[0][1])
        p.add_mesh(base, color="lightgray", line_width=1, opacity=0.5)
        for i, (pd, st, pull) in enumerate(parts):
            if pd.n_cells:
                p.add_mesh(pd, color=OVERLAY_COLORS[i % len(OVERLAY_COLORS)], line_width=4,
                           render_lines_as_tubes=True, label=f"{pull.direction}, F = {pull.force[levels[i]]:g} pN")
        p.add_mesh(box_outline(parts[0][1].box), color="black")
        p.add_text(f"{parts[0][2].run}: chains E_el > {threshold:g} aJ", font_size=10, color="black")
        if any(pd.n_cells for pd, _, _ in parts):
            p.add_legend(bcolor="white")
        files.append(_finish(p, out_prefix.with_name(out_prefix.name + ".png")))
    return files


def offscreen_available():
    """True if a pyvista off-screen render works here (EGL/OSMesa or a display)."""
    try:
        pv = _pv()
        p = pv.Plotter(off_screen=True, window_size=[64, 64])
        p.add_mesh(pv.Sphere())
        img = p.screenshot(return_img=True)
        p.close()
        return img is not None and img.size > 0
    except Exception:  # noqa: BLE001
        return False


os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
